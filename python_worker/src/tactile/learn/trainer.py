"""The trainer: one run of PPO-LSTM training, driven one epoch at a time (a rollout of
``horizon x num_envs`` steps plus its PPO updates) so that it owns the metrics, checkpoints,
signals, exact resume, evaluations and the result. Files a run writes: ``RunPaths`` and
docs/training.md."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import random
import sys
import time
from typing import Any

import numpy as np
import torch

from tactile.learn import checkpoint, tboard
from tactile.learn.evaluate import EVAL_SEED_OFFSET, EpisodeBatch, EpisodeSession, run_episodes
from tactile.learn.inputs import BadInput, EnvFactory, RunInputs, StopFlag
from tactile.learn.learner import BatchVecEnv, EpochAbandoned, build_agent, learner_version, seed_everything
from tactile.learn.metrics import MetricsLog, clean, successes_curve
from tactile.shared import core
from tactile.shared.fsio import atomic_write_text
from tactile.shared.protocol_io import Protocol
from tactile.shared.runfolder import RunPaths

CHECKPOINT_FORMAT = 2
"""Bump when the checkpoint's content changes (2: the separate value network's state)."""


def _mean(xs: list[Any]) -> float | None:
    """Mean of a list of loss tensors (scalars or one-element)."""
    if not xs:
        return None
    return float(torch.stack([torch.as_tensor(x).detach().float().mean() for x in xs]).mean())


class Trainer:
    """One run: env, agent, epoch loop, checkpoints, evaluation, result."""

    def __init__(
        self,
        inputs: RunInputs,
        paths: RunPaths,
        proto: Protocol,
        env_factory: EnvFactory,
        stop: StopFlag | None = None,
    ) -> None:
        self.inputs = inputs
        self.spec = spec = inputs.spec
        self.cfg = inputs.learner
        self.paths = paths
        self.proto = proto
        self.env_factory = env_factory
        self.stop = stop or StopFlag()
        b = spec["budget"]
        self.epochs = int(b["epochs"])
        self.num_envs = int(b["num_envs"])
        self.horizon = int(b["horizon"])
        self.checkpoint_every = int(b["checkpoint_every"])
        self.eval_every = int(b["eval_every"])
        self.eval_episodes = int(b["eval_episodes"])
        self.seed = int(spec["seed"])
        self.metrics = MetricsLog(paths.metrics)
        self.tb: tboard.TensorBoardLog | None = None
        self.wall_s = 0.0
        self.epoch = 0
        self._eval_env: Any = None

    # -- setup --------------------------------------------------------------------------------

    def build(self) -> None:
        """Env, adapter and agent, seeded from the spec."""
        torch.set_num_threads(self.cfg.torch_threads)
        seed_everything(self.seed)
        self.env = self.inputs.make_env(self.env_factory, self.num_envs, self.seed)
        self.vec = BatchVecEnv(self.env, privileged=self.cfg.asymmetric_critic)
        self.agent = build_agent(self.cfg, self.vec, num_envs=self.num_envs, horizon=self.horizon, seed=self.seed, epochs=self.epochs, device=self.inputs.task.device)
        self.agent.init_tensors()

    def start_fresh(self) -> None:
        self.agent.obs = self.agent.obs_to_tensors(self.vec.reset(seed=self.seed))
        self.agent.curr_frames = self.agent.batch_size_envs
        # lines of an earlier attempt that died before its first checkpoint are recomputed
        if self.paths.metrics.exists():
            self.metrics.truncate_after(0)
        if self.paths.evals.exists():
            MetricsLog(self.paths.evals).truncate_after(0)

    # -- state ----------------------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        """Everything to continue bit-identically from this epoch boundary."""
        a = self.agent
        return {
            "format": CHECKPOINT_FORMAT,
            "run_id": self.spec["run_id"],
            "epoch": self.epoch,
            "wall_s": self.wall_s,
            "learner_config": self.cfg.to_dict(),
            "budget": dict(self.spec["budget"]),
            # policy, optimiser, normalisers (inside the model), epoch/frame, env state + stats
            "rl_games": a.get_full_state_weights(),
            "counters": {
                "epoch_num": a.epoch_num,
                "frame": a.frame,
                "last_lr": a.last_lr,
                "entropy_coef": a.entropy_coef,
                "mean_rewards": a.mean_rewards,
                "last_mean_rewards": a.last_mean_rewards,
                "curr_frames": a.curr_frames,
            },
            "rollout": {
                "obs": {k: v.clone() for k, v in a.obs.items()},
                "dones": a.dones.clone(),
                "rnn_states": [s.clone() for s in a.rnn_states] if a.rnn_states is not None else None,
                "current_rewards": a.current_rewards.clone(),
                "current_shaped_rewards": a.current_shaped_rewards.clone(),
                "current_lengths": a.current_lengths.clone(),
                "meters": {
                    n: (getattr(a, n).mean.clone(), getattr(a, n).current_size)
                    for n in ("game_rewards", "game_shaped_rewards", "game_lengths")
                },
            },
            "central_value": _central_value_state(a),
            "rng": {
                "torch": torch.get_rng_state(),
                "numpy": np.random.get_state(),
                "python": random.getstate(),
            },
        }

    def load_state(self, st: dict[str, Any]) -> None:
        """Inverse of ``state`` (after ``build``)."""
        if st.get("format") != CHECKPOINT_FORMAT:
            raise BadInput(f"checkpoint format {st.get('format')} is not {CHECKPOINT_FORMAT}; delete {self.paths.checkpoints} to restart the run")
        b = st.get("budget", {})
        if (
            st.get("run_id") != self.spec["run_id"]
            or st.get("learner_config") != self.cfg.to_dict()
            or (b.get("num_envs"), b.get("horizon")) != (self.num_envs, self.horizon)
        ):
            raise BadInput(
                f"checkpoints in {self.paths.checkpoints} belong to another run or settings; move them away to restart, or restore the matching spec.json"
            )
        a = self.agent
        # through the adapter, so that rl_games learns whether the env gives tensors (its is_tensor_obses)
        a.obs_to_tensors(self.vec.reset(seed=self.seed))
        a.set_full_state_weights(st["rl_games"], set_epoch=True)
        c = st["counters"]
        a.epoch_num = c["epoch_num"]
        a.frame = c["frame"]
        a.last_lr = c["last_lr"]
        a.update_lr(a.last_lr)
        a.entropy_coef = c["entropy_coef"]
        a.mean_rewards = c["mean_rewards"]
        a.last_mean_rewards = c["last_mean_rewards"]
        a.curr_frames = c["curr_frames"]
        r = st["rollout"]
        a.obs = {k: v.clone() for k, v in r["obs"].items()}
        a.dones = r["dones"].clone()
        if r["rnn_states"] is not None:
            a.rnn_states = [s.clone() for s in r["rnn_states"]]
        a.current_rewards = r["current_rewards"].clone()
        a.current_shaped_rewards = r["current_shaped_rewards"].clone()
        a.current_lengths = r["current_lengths"].clone()
        for n, (mean, size) in r["meters"].items():
            getattr(a, n).mean = mean.clone()
            getattr(a, n).current_size = size
        _load_central_value_state(a, st["central_value"])
        torch.set_rng_state(st["rng"]["torch"])
        np.random.set_state(st["rng"]["numpy"])
        random.setstate(st["rng"]["python"])
        self.epoch = int(st["epoch"])
        self.wall_s = float(st["wall_s"])

    def save_checkpoint(self) -> None:
        p = checkpoint.save(self.paths.checkpoints, self.epoch, self.state())
        self.proto.emit("checkpoint", epoch=self.epoch, path=self.paths.rel(p))

    # -- the loop -------------------------------------------------------------------------------

    def run(self) -> int:
        """Train to the budget (or until a signal); returns the exit code."""
        self.build()
        found = checkpoint.load_latest(self.paths.checkpoints)
        if found is not None:
            path, st = found
            self.load_state(st)
            done = self.finished_result()
            if done is not None:
                print("the run is already finished; nothing to do", file=sys.stderr)
                self.proto.emit("started", run_id=self.spec["run_id"], resumed_from_epoch=self.epoch, pid=os.getpid())
                self.proto.emit("finished", score=done["score"], epochs=done["epochs"])
                return core.EXIT_FINISHED
            kept = self.metrics.truncate_after(self.epoch)
            if self.paths.evals.exists():
                # evaluations after the checkpoint are redone; so is the final one
                MetricsLog(self.paths.evals).truncate_after(self.epoch - 1 if self.epoch >= self.epochs else self.epoch)
            print(f"resuming from {path} (epoch {self.epoch}; {kept} metric lines kept)", file=sys.stderr)
        else:
            self.start_fresh()
        self.write_scene()
        self.proto.emit("started", run_id=self.spec["run_id"], resumed_from_epoch=self.epoch, pid=os.getpid())
        # events after this epoch (an earlier attempt's, redone now) are purged, as metrics.jsonl's lines are
        name = tboard.run_name(self.spec["config"]["label"], self.spec["object"]["name"], self.seed)
        self.tb = tboard.TensorBoardLog(self.paths.tensorboard, name, self.epoch)
        try:
            return self._train(found is not None)
        finally:
            self.tb.close()

    def _train(self, resumed: bool) -> int:
        """The epochs from here to the budget (or a signal), the last evaluation and the result."""
        last_saved = self.epoch if resumed else 0
        # a signal during a rollout abandons the epoch when the last completed one is on disk
        # (or nothing was trained yet); otherwise the epoch is finished and checkpointed
        self.vec.abandon = lambda: self.stop.set and last_saved == self.epoch
        while self.epoch < self.epochs:
            if self.stop.set:
                break
            try:
                self.train_one_epoch()
            except EpochAbandoned:
                print(f"abandoned epoch {self.epoch + 1}; resuming will redo it from the checkpoint", file=sys.stderr)
                break
            if (self.checkpoint_every and self.epoch % self.checkpoint_every == 0) or self.epoch == self.epochs:
                self.save_checkpoint()
                last_saved = self.epoch
            if self.stop.set:
                break
            if self.eval_every and self.epoch % self.eval_every == 0 and self.epoch < self.epochs:
                self.evaluate_and_record(self.epoch)
        if self.stop.set:
            return self.interrupted(last_saved)

        self.evaluate_and_record(self.epoch)
        if self.stop.set:
            return self.interrupted(last_saved)
        result = self.write_result()
        self.proto.emit("finished", score=result["score"], epochs=self.epoch)
        return core.EXIT_FINISHED

    def finished_result(self) -> dict[str, Any] | None:
        """The valid ``result.json`` of this run when training is already complete."""
        if self.epoch < self.epochs or not self.paths.result.exists():
            return None
        try:
            r = core.validate_result(json.loads(self.paths.result.read_text(encoding="utf-8")))
        except (ValueError, OSError) as e:
            print(f"{self.paths.result} is unreadable ({e}); finishing the run again from its last checkpoint", file=sys.stderr)
            return None
        return r if r.get("run_id") == self.spec["run_id"] and r.get("epochs") == self.epoch else None

    def interrupted(self, last_saved: int) -> int:
        if last_saved != self.epoch:
            self.save_checkpoint()
        name = self.stop.reason()
        saved = "its checkpoint is written" if self.epoch > 0 else "nothing was trained yet"
        self.proto.emit(
            "error",
            message=f"interrupted by {name} after epoch {self.epoch}; {saved}; run again to resume",
            kind="interrupted",
        )
        return core.EXIT_INTERRUPTED

    def train_one_epoch(self) -> None:
        a = self.agent
        self.vec.stats.clear()
        self.vec.step_time = 0.0
        t0 = time.perf_counter()
        a.update_epoch()
        (_, play_time, update_time, _, a_losses, c_losses, b_losses, entropies, kls, _, _) = a.train_epoch()
        a.dataset.update_values_dict(None)
        a.frame += a.curr_frames
        dt = time.perf_counter() - t0
        self.wall_s += dt
        self.epoch = int(a.epoch_num)
        steps = self.num_envs * self.horizon
        sps = steps / max(dt, 1e-9)
        s = self.vec.stats.summary()
        rec: dict[str, Any] = {
            "epoch": self.epoch,
            "env_steps": int(a.frame),
            "wall_s": self.wall_s,
            **s,
            "actor_loss": _mean(a_losses),
            "critic_loss": _mean(c_losses),
            "bounds_loss": _mean(b_losses),
            "entropy": _mean(entropies),
            "kl": _mean(kls),
            "lr": float(a.last_lr),
            "steps_per_s": sps,
            "env_time_s": self.vec.step_time,
            "rollout_time_s": play_time,
            "update_time_s": update_time,
            "epoch_time_s": dt,
        }
        self.metrics.append(rec)
        if self.tb is not None:
            self.tb.append(rec)
        self.proto.emit(
            "epoch",
            epoch=self.epoch,
            env_steps=int(a.frame),
            steps_per_s=sps,
            consecutive_successes=float(s["consecutive_successes"]),
            episode_return=clean(s["episode_return"]),
        )

    # -- evaluation -----------------------------------------------------------------------------

    def evaluate_and_record(self, epoch: int) -> list[dict[str, Any]]:
        """``eval_episodes`` deterministic episodes on a batch-1 env; recorded when possible."""
        if self.eval_episodes <= 0:
            return []
        if self._eval_env is None:
            self._eval_env = self.inputs.make_env(self.env_factory, 1, self.seed + EVAL_SEED_OFFSET)
        session = EpisodeSession(self.paths, self.proto, self.stop, self.inputs.recording_metadata(), record=True)
        eps = run_episodes(self.agent, self._eval_env, session, EpisodeBatch(epoch, self.eval_episodes, self.seed + EVAL_SEED_OFFSET * (epoch + 1)))
        if eps:
            line = {"epoch": epoch, "episodes": eps, "consecutive_successes_mean": sum(e["consecutive_successes"] for e in eps) / len(eps)}
            with open(self.paths.evals, "a", encoding="utf-8") as f:
                f.write(json.dumps(clean(line)) + "\n")
                f.flush()
                os.fsync(f.fileno())
        return eps

    # -- outputs --------------------------------------------------------------------------------

    def write_scene(self) -> None:
        if not self.paths.scene.exists():
            atomic_write_text(self.paths.scene, str(self.env.scene_xml()))

    def write_result(self) -> dict[str, Any]:
        rows = self.metrics.read()
        curve = successes_curve(rows, self.metrics.path)
        result = {
            "schema_version": core.RESULT_SCHEMA_VERSION,
            "run_id": self.spec["run_id"],
            "config": self.spec["config"],
            "object": self.spec["object"]["name"],
            "seed": self.seed,
            "epochs": self.epoch,
            "env_steps": int(self.agent.frame),
            "wall_s": self.wall_s,
            **core.curve_summary(curve),
            "scene_hash": hashlib.sha256(str(self.env.scene_xml()).encode()).hexdigest(),
            "versions": versions(),
        }
        result = core.validate_result(result)
        atomic_write_text(self.paths.result, json.dumps(result, indent=2) + "\n")
        return result


def _central_value_state(agent: Any) -> dict[str, Any] | None:
    """What the separate value network carries across epochs besides its weights (in
    ``get_full_state_weights``): its recurrent state, learning rate and counters."""
    if not agent.has_central_value:
        return None
    cv = agent.central_value_net
    return {
        "rnn_states": [s.clone() for s in cv.rnn_states] if cv.rnn_states is not None else None,
        "lr": cv.lr,
        "epoch_num": cv.epoch_num,
        "frame": cv.frame,
    }


def _load_central_value_state(agent: Any, st: dict[str, Any] | None) -> None:
    if st is None:
        return
    cv = agent.central_value_net
    if st["rnn_states"] is not None:
        cv.rnn_states = [s.clone() for s in st["rnn_states"]]
    cv.lr = st["lr"]
    cv.update_lr(cv.lr)
    cv.epoch_num = st["epoch_num"]
    cv.frame = st["frame"]


def versions() -> dict[str, str]:
    """Versions for ``result.json``."""
    try:
        import mujoco

        mj = mujoco.__version__
    except ImportError:
        mj = "missing"
    return {
        "tactile": core.VERSION,
        "mujoco": mj,
        "torch": torch.__version__,
        "learner": learner_version(),
        "python": platform.python_version(),
    }
