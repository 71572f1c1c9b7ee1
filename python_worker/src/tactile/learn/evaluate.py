"""Deterministic evaluation episodes (the policy's mean action), recorded as MCAP, and
``python -m tactile evaluate``.

Episodes run under forked torch/numpy/python RNG states, so training continues exactly as it
would without them. Each recorded episode is ``episodes/<core.episode_file(epoch, index)>`` and is
announced with one ``episode`` protocol line.
"""

from __future__ import annotations

import json
import math
import random
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tactile.episodes.recording import EpisodeRecorder
from tactile.learn import checkpoint
from tactile.learn.inputs import BadInput, EnvFactory, StopFlag, check_writable, default_env_factory, guarded, read_spec
from tactile.learn.learner import BatchVecEnv, build_agent
from tactile.learn.metrics import clean
from tactile.shared import core
from tactile.shared.protocol_io import Protocol, protocol_stdout
from tactile.shared.runfolder import RunPaths
from tactile.shared.xp import to_host

EVAL_SEED_OFFSET = 1_000_003
"""Evaluation envs are seeded ``seed + EVAL_SEED_OFFSET * (epoch + 1)`` (apart from training's)."""
MAX_EVAL_STEPS = 200_000
"""Guard: an evaluation episode longer than this is cut."""


@dataclass(frozen=True)
class EpisodeSession:
    """Where and how episodes of one run are played and kept."""

    paths: RunPaths
    proto: Protocol
    stop: StopFlag
    metadata: dict[str, Any]
    """The run's ``tactile.run`` metadata (``RunInputs.recording_metadata``)."""
    record: bool = True


@dataclass(frozen=True)
class EpisodeBatch:
    """Which episodes to play: ``count`` of them at ``epoch``, the env reset with ``seed``, file
    indices from ``first_index``."""

    epoch: int
    count: int
    seed: int
    first_index: int = 0


def run_episodes(agent: Any, env: Any, session: EpisodeSession, batch: EpisodeBatch) -> list[dict[str, Any]]:
    """Play ``batch`` on the batch-1 ``env`` with the agent's mean action; one summary dict per
    finished episode (an episode cut short by a signal is dropped, with its file)."""
    np_state, py_state = np.random.get_state(), random.getstate()
    model = agent.model
    was_training = model.training
    model.eval()
    out: list[dict[str, Any]] = []
    try:
        with torch.random.fork_rng(devices=[]), torch.no_grad():
            obs = np.asarray(to_host(env.reset(seed=batch.seed)), np.float32)
            for index in range(batch.first_index, batch.first_index + batch.count):
                if session.stop.set:
                    break
                played = _play_one(model, env, obs, session, batch.epoch, index)
                if played is None:
                    break
                summary, obs = played
                out.append(summary)
    finally:
        np.random.set_state(np_state)
        random.setstate(py_state)
        model.train(was_training)
    return out


def _open_recorder(session: EpisodeSession, epoch: int, index: int) -> tuple[EpisodeRecorder | None, Path | None]:
    if not session.record:
        return None, None
    session.paths.episodes.mkdir(parents=True, exist_ok=True)
    path = session.paths.episodes / core.episode_file(epoch, index)
    meta = {**session.metadata, "epoch": epoch, "episode": index}
    strings = {k: v if isinstance(v, str) else json.dumps(clean(v), sort_keys=True) for k, v in meta.items()}
    try:
        return EpisodeRecorder(str(path), strings), path
    except OSError as e:
        print(f"warning: cannot record {path} ({e}); the episode is played without a recording", file=sys.stderr)
        return None, None


def _play_one(model: Any, env: Any, obs: np.ndarray, session: EpisodeSession, epoch: int, index: int) -> tuple[dict[str, Any], np.ndarray] | None:
    """One episode from ``obs``; ``(summary, next observation)``, or ``None`` when a signal cut it."""
    recorder, path = _open_recorder(session, epoch, index)
    default = model.get_default_rnn_state()
    dev = next(model.parameters()).device  # the run's task.device
    rnn = [torch.zeros(s.shape[0], 1, s.shape[2], device=dev) for s in default] if default is not None else None
    ret, length, succ, dropped, finished = 0.0, 0, 0, False, False
    while length < MAX_EVAL_STEPS and not session.stop.set:
        frame = env.frame(0) if recorder is not None else None
        res = model({"is_train": False, "prev_actions": None, "obs": torch.from_numpy(obs).to(dev), "rnn_states": rnn})
        rnn = res["rnn_states"]
        action = torch.clamp(res["mus"], -1.0, 1.0).cpu().numpy()
        r = env.step(action).host()
        length += 1
        ret += float(r.reward[0])
        succ = int(r.successes[0])
        if recorder is not None and frame is not None:
            # the errors this step's action led to (before any goal change)
            frame = {**frame, "rot_error": float(r.rot_error[0]), "pos_error": float(r.pos_error[0])}
            terms = {k: float(v[0]) for k, v in r.reward_terms.items()}
            try:
                recorder.add_step(frame, action[0], terms, bool(r.goal_reached[0]), bool(r.dropped[0]))
            except OSError as e:
                print(f"warning: writing {path} failed ({e}); the episode is not recorded", file=sys.stderr)
                recorder.abort()
                recorder, path = None, None
        obs = np.asarray(r.obs, np.float32)
        if bool(r.terminated[0]) or bool(r.truncated[0]):
            dropped, finished = bool(r.dropped[0]), True
            break
    if recorder is not None:
        if finished:
            recorder.close()
        else:
            recorder.abort()
            path = None
    if not finished:
        return None
    summary: dict[str, Any] = {"episode": index, "consecutive_successes": float(succ), "return": ret, "length": length, "dropped": dropped}
    if path is not None:
        summary["path"] = session.paths.rel(path)
        session.proto.emit("episode", epoch=epoch, path=summary["path"], consecutive_successes=float(succ))
    return summary, obs


# ---------------------------------------------------------------------------------------------
# the evaluate command


def run_evaluate(run_dir: Path, episodes: int, record: bool, proto: Protocol, env_factory: EnvFactory | None = None) -> int:
    """Evaluate the latest checkpoint; prints ``episode`` lines then one summary JSON object."""
    paths = RunPaths(Path(run_dir))
    stop = StopFlag()

    def evaluate() -> int:
        inputs = read_spec(paths)
        found = checkpoint.load_latest(paths.checkpoints)
        if found is None:
            raise BadInput(f"no checkpoint in {paths.checkpoints}; train the run first (`python -m tactile train --run-dir {paths.root}`)")
        if record:
            check_writable(paths)
        _, st = found
        cfg = inputs.learner
        torch.set_num_threads(cfg.torch_threads)
        env = inputs.make_env(env_factory or default_env_factory(), 1, inputs.seed + EVAL_SEED_OFFSET)
        vec = BatchVecEnv(env, privileged=cfg.asymmetric_critic)
        # a batch-1 agent: only the model's weights and normalisers are used; its horizon splits into
        # whole sequences for the actor's and the critic's minibatches alike (rl_games asserts both)
        horizon = cfg.seq_length * math.lcm(cfg.num_minibatches, cfg.critic_minibatches)
        agent = build_agent(cfg, vec, num_envs=1, horizon=horizon, seed=inputs.seed, device=inputs.task.device)
        agent.set_weights(st["rl_games"])
        epoch = int(st["epoch"])
        # never overwrite the training run's episodes of this epoch: continue their numbering
        taken = [n for e, n, _ in paths.episode_files() if e == epoch]
        first = max(taken) + 1 if taken else 0
        session = EpisodeSession(paths, proto, stop, inputs.recording_metadata(), record=record)
        eps = run_episodes(agent, env, session, EpisodeBatch(epoch, episodes, inputs.seed + EVAL_SEED_OFFSET * (epoch + 1) + 17 + first, first))
        cs = [e["consecutive_successes"] for e in eps]
        summary = {
            "summary": "evaluation",
            "run_id": inputs.run_id,
            "epoch": epoch,
            "episodes": len(eps),
            "consecutive_successes_mean": (sum(cs) / len(cs)) if cs else None,
            "consecutive_successes": cs,
            "returns": [e["return"] for e in eps],
            "lengths": [e["length"] for e in eps],
        }
        proto.write_json(json.dumps(clean(summary)))
        if stop.set:
            proto.emit("error", message="evaluation interrupted", kind="interrupted")
            return core.EXIT_INTERRUPTED
        return core.EXIT_FINISHED

    return guarded(proto, stop, evaluate)


def main_evaluate(args: Any, env_factory: EnvFactory | None = None) -> int:
    """``python -m tactile evaluate --run-dir DIR --episodes N [--record]``."""
    with protocol_stdout() as proto:
        return run_evaluate(Path(args.run_dir), int(args.episodes), bool(args.record), proto, env_factory)
