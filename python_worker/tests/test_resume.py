"""Interrupt a real worker process (SIGTERM, SIGKILL), resume it, compare with an uninterrupted run."""

from __future__ import annotations

import io
import json
import signal
import subprocess

import pytest
import torch

from tactile.learn.train import run_train
from tactile.shared import core
from tactile.shared.protocol_io import Protocol

from dummy_env import make_dummy_batch_env, make_spec, worker_command, write_spec

torch.set_num_threads(1)

TIMING = {"wall_s", "steps_per_s", "env_time_s", "rollout_time_s", "update_time_s", "epoch_time_s"}
SPEC = make_spec(epochs=30, num_envs=4, checkpoint_every=2, eval_every=5, eval_episodes=1, seed=11)


def untimed_metrics(run_dir):
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def resume_in_process(run_dir):
    out = io.StringIO()
    code = run_train(run_dir, Protocol(out), make_dummy_batch_env)
    return code, [json.loads(line) for line in out.getvalue().splitlines()]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Metrics of the uninterrupted run (same spec, same seed)."""
    d = tmp_path_factory.mktemp("full")
    write_spec(d, SPEC)
    assert resume_in_process(d)[0] == 0
    return untimed_metrics(d)


def start_worker(run_dir):
    write_spec(run_dir, SPEC)
    with open(run_dir.parent / f"{run_dir.name}.stderr", "w") as err:  # the child keeps its own descriptor
        return subprocess.Popen(worker_command(run_dir), stdout=subprocess.PIPE, stderr=err, text=True)


def read_until(proc, predicate):
    """Protocol lines until one satisfies ``predicate`` (every stdout line must be JSON)."""
    lines = []
    for raw in proc.stdout:
        line = json.loads(raw)  # anything else on stdout fails here
        assert line["v"] == core.PROTOCOL_VERSION
        lines.append(line)
        if predicate(line):
            return lines
    raise AssertionError(f"worker ended without the expected line; got {lines}")


def test_sigterm_checkpoints_the_last_epoch_and_resume_matches(tmp_path, reference):
    cut = tmp_path / "cut"
    proc = start_worker(cut)
    read_until(proc, lambda ln: ln["event"] == "epoch" and ln["epoch"] == 3)
    proc.send_signal(signal.SIGTERM)
    rest = [json.loads(raw) for raw in proc.stdout]
    assert proc.wait(timeout=60) == core.EXIT_INTERRUPTED
    assert rest[-1]["event"] == "error" and rest[-1]["kind"] == "interrupted"
    stopped_at = max(ln["epoch"] for ln in rest if ln["event"] in ("epoch", "checkpoint")) if rest[:-1] else 3
    assert any(ln["event"] == "checkpoint" and ln["epoch"] == stopped_at for ln in rest) or stopped_at % 2 == 0
    assert stopped_at < SPEC["budget"]["epochs"], "the worker finished before the signal; make the run longer"

    code, lines = resume_in_process(cut)
    assert code == 0 and lines[0]["resumed_from_epoch"] == stopped_at
    assert untimed_metrics(cut) == reference


def test_sigkill_after_a_checkpoint_resumes_from_it_and_matches(tmp_path, reference):
    cut = tmp_path / "cut"
    proc = start_worker(cut)
    read_until(proc, lambda ln: ln["event"] == "checkpoint" and ln["epoch"] >= 4)
    read_until(proc, lambda ln: ln["event"] == "epoch")  # metrics beyond the checkpoint exist
    proc.kill()
    proc.wait(timeout=60)
    assert not (cut / "result.json").exists()
    rows_before = len((cut / "metrics.jsonl").read_text().splitlines())

    code, lines = resume_in_process(cut)
    assert code == 0
    resumed = lines[0]["resumed_from_epoch"]
    assert resumed >= 4 and resumed % 2 == 0 and rows_before > resumed
    assert untimed_metrics(cut) == reference


def test_real_env_tiny_run_and_resume_are_bit_identical(tmp_path):
    import os

    from tactile.sim import factory as env_mod

    spec = make_spec(epochs=4, num_envs=4, horizon=16, checkpoint_every=2, eval_every=2, eval_episodes=1, seed=2,
                     learner={"dense_units": 64, "lstm_units": 64})
    full, cut = tmp_path / "full", tmp_path / "cut"
    write_spec(full, spec)
    write_spec(cut, spec)
    out = io.StringIO()
    assert run_train(full, Protocol(out), env_mod.make_batch_env) == 0
    lines = [json.loads(line) for line in out.getvalue().splitlines()]
    episodes = [ln for ln in lines if ln["event"] == "episode"]
    assert [e["epoch"] for e in episodes] == [2, 4]
    assert all((full / e["path"]).is_file() for e in episodes)
    result = json.loads((full / "result.json").read_text())
    assert core.validate_result(result) == result and result["epochs"] == 4
    assert (full / "scene.xml").read_text().lstrip().startswith("<mujoco")

    steps = [0]

    def interrupting(**kw):
        env = env_mod.make_batch_env(**kw)
        if kw["num_envs"] > 1:
            inner = env.step

            def step(actions):
                steps[0] += 1
                if steps[0] == 2 * 16 + 7:  # inside epoch 3
                    os.kill(os.getpid(), signal.SIGTERM)
                return inner(actions)

            env.step = step
        return env

    assert run_train(cut, Protocol(io.StringIO()), interrupting) == core.EXIT_INTERRUPTED
    assert run_train(cut, Protocol(io.StringIO()), env_mod.make_batch_env) == 0
    assert untimed_metrics(cut) == untimed_metrics(full)
