"""The train and evaluate commands on the dummy env: outputs, learning, bad input."""

from __future__ import annotations

import io
import json
import os
import signal
import zipfile

import pytest
import torch

from tactile.learn import checkpoint
from tactile.learn.evaluate import run_evaluate
from tactile.learn.train import run_train
from tactile.shared import core
from tactile.shared.protocol_io import Protocol

from dummy_env import DummyBatchEnv, make_dummy_batch_env, make_spec, protocol_lines, write_spec

torch.set_num_threads(1)

TIMING = {"wall_s", "steps_per_s", "env_time_s", "rollout_time_s", "update_time_s", "epoch_time_s"}


def train(run_dir, factory=make_dummy_batch_env):
    out = io.StringIO()
    code = run_train(run_dir, Protocol(out), factory)
    return code, protocol_lines(out.getvalue())


def metrics(run_dir):
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def untimed(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def test_tiny_run_writes_metrics_checkpoints_and_result(tmp_path):
    write_spec(tmp_path, make_spec(epochs=5, checkpoint_every=2, eval_episodes=2))
    code, lines = train(tmp_path)
    assert code == core.EXIT_FINISHED
    events = [ln["event"] for ln in lines]
    assert events[0] == "started" and lines[0]["resumed_from_epoch"] == 0
    assert events[-1] == "finished" and lines[-1]["epochs"] == 5
    assert [ln["epoch"] for ln in lines if ln["event"] == "epoch"] == [1, 2, 3, 4, 5]
    assert [ln["epoch"] for ln in lines if ln["event"] == "checkpoint"] == [2, 4, 5]
    rows = metrics(tmp_path)
    assert [r["epoch"] for r in rows] == [1, 2, 3, 4, 5]
    assert rows[-1]["env_steps"] == 5 * 4 * 16
    for key in ("consecutive_successes", "consecutive_successes_mean", "episodes_finished", "success_rate", "drop_rate",
                "episode_return", "reward_dist", "reward_success", "actor_loss", "critic_loss", "entropy", "kl", "lr", "steps_per_s"):
        assert key in rows[0], key
    assert [e for e, _ in checkpoint.list_checkpoints(tmp_path / "checkpoints")] == [4, 5]
    result = json.loads((tmp_path / "result.json").read_text())
    assert core.validate_result(result) == result
    assert result["epochs"] == 5 and result["smoothing_window"] == 50 and result["env_steps"] == 320
    assert result["versions"]["learner"].startswith("rl_games")
    assert result["final_consecutive_successes"] == rows[-1]["consecutive_successes"]
    assert lines[-1]["score"] == pytest.approx(result["score"])
    assert (tmp_path / "scene.xml").exists()
    ev = json.loads((tmp_path / "eval.jsonl").read_text().splitlines()[-1])
    assert ev["epoch"] == 5 and len(ev["episodes"]) == 2

    # evaluate: the latest checkpoint, N episodes, one summary object last
    out = io.StringIO()
    assert run_evaluate(tmp_path, 3, False, Protocol(out), make_dummy_batch_env) == 0
    summary = protocol_lines(out.getvalue())[-1]
    assert summary["summary"] == "evaluation" and summary["epoch"] == 5 and summary["episodes"] == 3
    assert len(summary["consecutive_successes"]) == 3

    # a finished run started again does not train or evaluate again
    evals = (tmp_path / "eval.jsonl").read_text()
    code, lines = train(tmp_path)
    assert code == 0 and [ln["event"] for ln in lines] == ["started", "finished"]
    assert len(metrics(tmp_path)) == 5 and (tmp_path / "eval.jsonl").read_text() == evals


def test_learning_improves_the_return(tmp_path):
    # copy-the-target is easy: a fixed seed, a few epochs, clear improvement
    learner = {"dense_units": 32, "lstm_units": 32, "learning_rate": 3e-3, "reward_scale": 1.0, "sigma_init": -1.0, "gamma": 0.9}
    write_spec(tmp_path, make_spec(epochs=30, num_envs=8, checkpoint_every=0, eval_episodes=0, learner=learner, seed=5))
    code, _ = train(tmp_path)
    assert code == 0
    rows = metrics(tmp_path)
    dist = [r["reward_dist"] for r in rows]
    first, last = sum(dist[:5]) / 5, sum(dist[-5:]) / 5
    print("reward_dist first/last 5 epochs:", first, last, "cs:", [round(r["consecutive_successes"], 2) for r in rows])
    assert last > first + 0.25 * abs(first), (first, last)
    cs = [r["consecutive_successes"] for r in rows]
    assert sum(cs[-5:]) > 2 * sum(cs[:5]), cs  # measured: about 5x


@pytest.mark.parametrize(
    ("checkpoint_every", "saved", "resumed"),
    [
        (4, [3], 3),  # epoch 2 is not on disk: epoch 3 is finished and checkpointed
        (1, [1, 2], 2),  # epoch 2 is on disk: epoch 3 is abandoned
    ],
)
def test_sigint_in_process_then_resume_matches_an_uninterrupted_run(tmp_path, checkpoint_every, saved, resumed):
    spec = make_spec(epochs=6, checkpoint_every=checkpoint_every, eval_every=2, eval_episodes=1)
    full, cut = tmp_path / "full", tmp_path / "cut"
    write_spec(full, spec)
    write_spec(cut, spec)
    assert train(full)[0] == 0

    class SignalAfter(DummyBatchEnv):
        """Sends itself SIGINT in the middle of epoch 3 (16 steps per epoch)."""

        steps = 0

        def step(self, actions):
            SignalAfter.steps += 1
            if SignalAfter.steps == 2 * 16 + 5:
                os.kill(os.getpid(), signal.SIGINT)
            return super().step(actions)

    def factory(**kw):
        return SignalAfter(num_envs=kw["num_envs"], seed=kw["seed"]) if kw["num_envs"] > 1 else make_dummy_batch_env(**kw)

    code, lines = train(cut, factory)
    assert code == core.EXIT_INTERRUPTED
    assert lines[-1]["event"] == "error" and lines[-1]["kind"] == "interrupted"
    assert [ln["epoch"] for ln in lines if ln["event"] == "checkpoint"] == saved
    assert len(metrics(cut)) == resumed
    code, lines = train(cut)
    assert code == 0 and lines[0]["resumed_from_epoch"] == resumed
    assert untimed(metrics(cut)) == untimed(metrics(full))
    a = json.loads((full / "result.json").read_text())
    b = json.loads((cut / "result.json").read_text())
    assert {k: v for k, v in a.items() if k != "wall_s"} == {k: v for k, v in b.items() if k != "wall_s"}


def test_missing_spec_is_bad_input(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    code, lines = train(tmp_path)
    assert code == core.EXIT_BAD_INPUT
    assert lines == [lines[0]] and lines[0]["kind"] == "bad_input" and "spec.json is missing" in lines[0]["message"]
    assert (tmp_path / "keep.txt").read_text() == "mine"


def test_malformed_spec_is_bad_input_and_files_are_kept(tmp_path):
    (tmp_path / "spec.json").write_text('{"schema_version": 1,')
    (tmp_path / "metrics.jsonl").write_text('{"epoch": 1}\n')
    code, lines = train(tmp_path)
    assert code == core.EXIT_BAD_INPUT and lines[-1]["kind"] == "bad_input"
    assert "spec.json" in lines[-1]["message"] and "fix" in lines[-1]["message"]
    assert (tmp_path / "spec.json").read_text() == '{"schema_version": 1,'
    assert (tmp_path / "metrics.jsonl").read_text() == '{"epoch": 1}\n'


def test_unknown_learner_key_suggests_the_right_one(tmp_path):
    spec = make_spec()
    spec["learner"]["lstm_unit"] = 32  # a hand-edited spec.json
    write_spec(tmp_path, spec)
    code, lines = train(tmp_path)
    assert code == core.EXIT_BAD_INPUT
    assert "unknown learner setting `lstm_unit`" in lines[-1]["message"] and "did you mean `lstm_units`" in lines[-1]["message"]


def test_unknown_task_key_is_bad_input_before_any_env_is_built(tmp_path):
    spec = make_spec()
    spec["task"]["succes_tolerance"] = 0.2
    write_spec(tmp_path, spec)
    code, lines = train(tmp_path)
    assert code == core.EXIT_BAD_INPUT and lines[-1]["kind"] == "bad_input"
    assert "unknown task setting `succes_tolerance`" in lines[-1]["message"]
    assert "did you mean `success_tolerance`" in lines[-1]["message"]


def test_unwritable_run_dir_is_bad_input(tmp_path):
    write_spec(tmp_path, make_spec())
    if os.geteuid() == 0:  # root ignores permissions: make the probe file impossible instead
        (tmp_path / f".write-probe-{os.getpid()}").mkdir()
    else:
        tmp_path.chmod(0o500)
    try:
        code, lines = train(tmp_path)
    finally:
        tmp_path.chmod(0o700)
    assert code == core.EXIT_BAD_INPUT and "not writable" in lines[-1]["message"]
    assert (tmp_path / "spec.json").exists() and not (tmp_path / "metrics.jsonl").exists()


def test_checkpoints_of_other_settings_are_refused(tmp_path):
    write_spec(tmp_path, make_spec(epochs=2, checkpoint_every=1, eval_episodes=0))
    assert train(tmp_path)[0] == 0
    before = sorted(p.name for p in (tmp_path / "checkpoints").iterdir())
    write_spec(tmp_path, make_spec(epochs=2, checkpoint_every=1, eval_episodes=0, learner={"dense_units": 16, "lstm_units": 32}))
    code, lines = train(tmp_path)
    assert code == core.EXIT_BAD_INPUT and "another run or settings" in lines[-1]["message"]
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == before
    assert len(metrics(tmp_path)) == 2


def test_a_torn_newest_checkpoint_falls_back_to_the_previous(tmp_path):
    d = tmp_path / "checkpoints"
    checkpoint.save(d, 2, {"epoch": 2})
    checkpoint.save(d, 4, {"epoch": 4})
    checkpoint.save(d, 6, {"epoch": 6})
    assert [e for e, _ in checkpoint.list_checkpoints(d)] == [4, 6]
    checkpoint.path_for(d, 6).write_bytes(b"torn")
    path, state = checkpoint.load_latest(d)
    assert path == checkpoint.path_for(d, 4) and state == {"epoch": 4}
    assert not list(d.glob(".*tmp*"))


def test_a_flipped_byte_in_a_checkpoint_falls_back_with_a_warning_naming_it(tmp_path, capsys):
    """``torch.load`` reads a flipped bit in tensor data without complaint (100 became
    100.00049); the zip CRC-32 recorded when the checkpoint was written does not match."""
    d = tmp_path / "checkpoints"
    checkpoint.save(d, 2, {"epoch": 2, "w": torch.full((256,), 100.0)})
    checkpoint.save(d, 4, {"epoch": 4, "w": torch.full((256,), 100.0)})
    newest = checkpoint.path_for(d, 4)
    data = bytearray(newest.read_bytes())
    with zipfile.ZipFile(newest) as z:
        info = next(i for i in z.infolist() if i.filename.endswith("/data/0"))
    # The entry's bytes start after its local header: 30 bytes, then the name and the local extra
    # field, whose lengths the header holds (torch pads the local extra field for alignment).
    h = info.header_offset
    start = h + 30 + int.from_bytes(data[h + 26 : h + 28], "little") + int.from_bytes(data[h + 28 : h + 30], "little")
    data[start + 2] ^= 0x01
    newest.write_bytes(bytes(data))
    assert torch.load(newest, weights_only=False)["w"][0].item() != 100.0, "torch.load takes the flipped value"
    assert checkpoint.damage(newest) is not None and checkpoint.damage(checkpoint.path_for(d, 2)) is None
    path, state = checkpoint.load_latest(d)
    assert path == checkpoint.path_for(d, 2) and state["epoch"] == 2
    err = capsys.readouterr().err
    assert str(newest) in err and "CRC-32" in err, err


def test_evaluate_works_when_the_critic_splits_the_batch_differently(tmp_path):
    # one actor minibatch, two critic minibatches: the batch-1 evaluation agent's horizon must split
    # into whole sequences for both (rl_games asserts it when it builds the critic)
    from dummy_env import FAST_LEARNER

    write_spec(tmp_path, make_spec(epochs=1, checkpoint_every=1, learner={**FAST_LEARNER, "num_minibatches": 1, "critic_minibatches": 2}))
    assert train(tmp_path)[0] == 0
    out = io.StringIO()
    assert run_evaluate(tmp_path, 1, False, Protocol(out), make_dummy_batch_env) == 0
    assert protocol_lines(out.getvalue())[-1]["episodes"] == 1


def test_a_closed_stdout_checkpoints_the_last_epoch_and_exits_interrupted(tmp_path):
    """The orchestrator killed (``kill -9 tactile``) in epoch 2: the worker's stdout pipe loses its
    reader. The worker drops its protocol lines, stops after the epoch and checkpoints it (with
    ``checkpoint_every`` far away), then exits 3; run again, it resumes from there."""
    spec = make_spec(epochs=8, checkpoint_every=100)
    write_spec(tmp_path, spec)
    r, w = os.pipe()
    stream = io.TextIOWrapper(os.fdopen(w, "wb", buffering=0), encoding="utf-8", line_buffering=True, write_through=True)

    class ReaderGone(DummyBatchEnv):
        """Closes the pipe's read end in the middle of epoch 2 (16 steps per epoch)."""

        steps = 0

        def step(self, actions):
            ReaderGone.steps += 1
            if ReaderGone.steps == 16 + 5:
                os.close(r)
            return super().step(actions)

    def factory(**kw):
        return ReaderGone(num_envs=kw["num_envs"], seed=kw["seed"]) if kw["num_envs"] > 1 else make_dummy_batch_env(**kw)

    code = run_train(tmp_path, Protocol(stream), factory)
    assert code == core.EXIT_INTERRUPTED
    saved = sorted(p.name for p in (tmp_path / "checkpoints").glob("epoch-*.pt"))
    assert saved == ["epoch-00002.pt"], saved
    assert len(metrics(tmp_path)) == 2
    code, lines = train(tmp_path)
    assert code == 0 and lines[0]["resumed_from_epoch"] == 2


def test_tensorboard_events_mirror_the_metrics_and_a_resume_purges_what_it_redoes(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    def steps(run_dir):
        [name] = [p for p in (run_dir / "tensorboard").iterdir() if p.is_dir()]
        ea = EventAccumulator(str(name), size_guidance={"scalars": 0})
        ea.Reload()
        return name.name, [(e.step, e.value) for e in ea.Scalars("consecutive_successes")]

    spec = make_spec(epochs=6, checkpoint_every=2, eval_episodes=0)
    full, cut = tmp_path / "full", tmp_path / "cut"
    write_spec(full, spec)
    write_spec(cut, spec)
    assert train(full)[0] == 0
    name, events = steps(full)
    assert name == "FFdis_THdis_tennis_s3", "tagged by configuration, object and seed"
    rows = metrics(full)
    assert [s for s, _ in events] == [1, 2, 3, 4, 5, 6]
    assert [round(v, 5) for _, v in events] == [round(r["consecutive_successes"], 5) for r in rows]

    class SignalAfter(DummyBatchEnv):
        """SIGINT in epoch 4 (16 steps per epoch): epoch 4 is finished, then the run stops."""

        steps = 0

        def step(self, actions):
            SignalAfter.steps += 1
            if SignalAfter.steps == 3 * 16 + 5:
                os.kill(os.getpid(), signal.SIGINT)
            return super().step(actions)

    def factory(**kw):
        return SignalAfter(num_envs=kw["num_envs"], seed=kw["seed"]) if kw["num_envs"] > 1 else make_dummy_batch_env(**kw)

    assert train(cut, factory)[0] == core.EXIT_INTERRUPTED
    assert train(cut)[0] == 0
    _, resumed = steps(cut)
    assert [s for s, _ in resumed] == [1, 2, 3, 4, 5, 6], "no epoch twice after the resume"
    assert [round(v, 5) for _, v in resumed] == [round(v, 5) for _, v in events], "the same curve as the uninterrupted run"
