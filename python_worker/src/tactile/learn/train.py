"""``python -m tactile train`` and ``evaluate``: one run of PPO-LSTM training, resumable.

The worker reads ``DIR/spec.json``, builds the batch env and the rl_games agent, and drives the
agent one epoch at a time (rollout of ``horizon x num_envs`` steps plus its PPO updates) so that it
owns the metrics, checkpoints, signals and resume. Protocol lines go to stdout
(``tactile.shared.protocol_io``); logs to stderr. Files a run writes: see ``RunPaths`` and
docs/training.md.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import random
import signal
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tactile.learn import checkpoint
from tactile.shared import core
from tactile.learn.learner import BatchVecEnv, EpochAbandoned, LearnerConfig, build_agent, learner_version, seed_everything
from tactile.shared.fsio import atomic_write_text
from tactile.learn.metrics import SMOOTHING_WINDOW, MetricsLog, clean, score
from tactile.shared.protocol_io import Protocol, protocol_stdout

EnvFactory = Callable[..., Any]
"""``(object_spec, regions, tactile_slots, num_envs, seed, task_overrides) -> BatchEnv``."""

CHECKPOINT_FORMAT = 1
EVAL_SEED_OFFSET = 1_000_003
"""Evaluation envs are seeded ``seed + EVAL_SEED_OFFSET * epoch`` (separate from training)."""
MAX_EVAL_STEPS = 200_000
"""Guard: an evaluation episode longer than this is cut."""


class BadInput(Exception):
    """The spec or the run folder is unusable; the message names the problem and the fix."""


@dataclass(frozen=True)
class RunPaths:
    """Every file of a run folder, in one place."""

    root: Path

    @property
    def spec(self) -> Path:
        return self.root / core.run_layout()["spec"]

    @property
    def metrics(self) -> Path:
        return self.root / core.run_layout()["metrics"]

    @property
    def checkpoints(self) -> Path:
        return self.root / core.run_layout()["checkpoints"]

    @property
    def episodes(self) -> Path:
        return self.root / core.run_layout()["episodes"]

    @property
    def evals(self) -> Path:
        return self.root / core.run_layout()["evals"]

    @property
    def result(self) -> Path:
        return self.root / core.run_layout()["result"]

    @property
    def scene(self) -> Path:
        return self.root / core.run_layout()["scene"]

    def rel(self, p: Path) -> str:
        return str(p.relative_to(self.root))


# ---------------------------------------------------------------------------------------------
# input


def read_spec(paths: RunPaths) -> tuple[dict[str, Any], LearnerConfig]:
    """The validated spec and learner config; ``BadInput`` otherwise."""
    if not paths.root.is_dir():
        raise BadInput(f"run folder {paths.root} does not exist; create it and write spec.json (`tactile run` does)")
    if not paths.spec.is_file():
        raise BadInput(f"{paths.spec} is missing; `tactile run` writes it, or pass the folder that holds it")
    try:
        text = paths.spec.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise BadInput(f"{paths.spec}: cannot read it ({e}); check its permissions and encoding") from e
    try:
        spec = core.load_spec(text)
    except ValueError as e:
        raise BadInput(f"{paths.spec}: {e}; fix the file or rerun `tactile run` to rewrite it") from e
    try:
        cfg = LearnerConfig.from_overrides(spec.get("learner", {}))
        b = spec["budget"]
        cfg.check_budget(int(b["num_envs"]), int(b["horizon"]))
    except ValueError as e:
        raise BadInput(f"{paths.spec}: {e}; fix the plan's learner settings") from e
    try:
        from tactile.sim.task import TaskConfig

        TaskConfig.from_overrides(spec.get("task", {}))
    except ValueError as e:
        raise BadInput(f"{paths.spec}: task: {e}; fix the plan's task settings") from e
    return spec, cfg


def check_writable(paths: RunPaths) -> None:
    """``BadInput`` unless files can be created in the run folder."""
    probe = paths.root / f".write-probe-{os.getpid()}"
    try:
        with open(probe, "w") as f:
            f.write("ok")
        probe.unlink()
    except OSError as e:
        raise BadInput(f"run folder {paths.root} is not writable ({e.strerror}); fix its permissions or free disk space") from e


def default_env_factory() -> EnvFactory:
    """``tactile.sim.env.make_batch_env``."""
    from tactile.sim.env import make_batch_env

    return make_batch_env


def make_env(factory: EnvFactory, spec: dict[str, Any], num_envs: int, seed: int) -> Any:
    """The spec's env with ``num_envs`` environments (the task settings were checked by ``read_spec``)."""
    return _call_factory(factory, spec, num_envs, seed)


def _call_factory(factory: EnvFactory, spec: dict[str, Any], num_envs: int, seed: int) -> Any:
    return factory(
        object_spec=spec["object"],
        regions=list(spec["config"]["regions"]),
        tactile_slots=int(spec["tactile_slots"]),
        num_envs=num_envs,
        seed=seed,
        task_overrides=dict(spec.get("task", {})),
    )


# ---------------------------------------------------------------------------------------------
# signals


class StopFlag:
    """Set by SIGTERM/SIGINT; the loop checks it at epoch boundaries and inside evaluations."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict[int, Any] = {}

    def install(self) -> None:
        for s in (signal.SIGTERM, signal.SIGINT):
            self._old[s] = signal.signal(s, self._handle)

    def restore(self) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()

    def _handle(self, signum: int, frame: Any) -> None:
        self.signum = signum
        print(f"received {signal.Signals(signum).name}: stopping after this epoch", file=sys.stderr)

    @property
    def set(self) -> bool:
        return self.signum is not None


# ---------------------------------------------------------------------------------------------
# the trainer


def _mean(xs: list[Any]) -> float | None:
    """Mean of a list of loss tensors (scalars or one-element)."""
    if not xs:
        return None
    return float(torch.stack([torch.as_tensor(x).detach().float().mean() for x in xs]).mean())


class Trainer:
    """One run: env, agent, epoch loop, checkpoints, evaluation, result."""

    def __init__(
        self,
        spec: dict[str, Any],
        cfg: LearnerConfig,
        paths: RunPaths,
        proto: Protocol,
        env_factory: EnvFactory,
        stop: StopFlag | None = None,
    ) -> None:
        self.spec = spec
        self.cfg = cfg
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
        self.wall_s = 0.0
        self.epoch = 0
        self._eval_env: Any = None

    # -- setup --------------------------------------------------------------------------------

    def build(self) -> None:
        """Env, adapter and agent, seeded from the spec."""
        torch.set_num_threads(self.cfg.torch_threads)
        seed_everything(self.seed)
        self.env = make_env(self.env_factory, self.spec, self.num_envs, self.seed)
        self.vec = BatchVecEnv(self.env, privileged=self.cfg.asymmetric_critic)
        self.agent = build_agent(self.cfg, self.vec, num_envs=self.num_envs, horizon=self.horizon, seed=self.seed, epochs=self.epochs)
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
        self.env.reset(seed=self.seed)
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

        last_saved = self.epoch if found is not None else 0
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
        except (ValueError, OSError):
            return None
        return r if r.get("run_id") == self.spec["run_id"] and r.get("epochs") == self.epoch else None

    def interrupted(self, last_saved: int) -> int:
        if last_saved != self.epoch:
            self.save_checkpoint()
        name = signal.Signals(self.stop.signum).name if self.stop.signum else "signal"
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
            self._eval_env = make_env(self.env_factory, self.spec, 1, self.seed + EVAL_SEED_OFFSET)
        eps = run_episodes(
            self.agent,
            self._eval_env,
            self.eval_episodes,
            seed=self.seed + EVAL_SEED_OFFSET * (epoch + 1),
            epoch=epoch,
            paths=self.paths,
            record=True,
            metadata=self.recording_metadata(),
            proto=self.proto,
            stop=self.stop,
        )
        if eps:
            line = {"epoch": epoch, "episodes": eps, "consecutive_successes_mean": sum(e["consecutive_successes"] for e in eps) / len(eps)}
            with open(self.paths.evals, "a", encoding="utf-8") as f:
                f.write(json.dumps(clean(line)) + "\n")
                f.flush()
                os.fsync(f.fileno())
        return eps

    def recording_metadata(self) -> dict[str, Any]:
        return {
            "run_id": self.spec["run_id"],
            "config": self.spec["config"],
            "object": self.spec["object"],
            "seed": self.seed,
        }

    # -- outputs --------------------------------------------------------------------------------

    def scene_text(self) -> str:
        try:
            return str(self.env.scene_xml())
        except Exception as e:  # an env without a scene still trains
            print(f"warning: no scene xml: {e}", file=sys.stderr)
            return ""

    def write_scene(self) -> None:
        if not self.paths.scene.exists():
            text = self.scene_text()
            if text:
                atomic_write_text(self.paths.scene, text)

    def write_result(self) -> dict[str, Any]:
        rows = self.metrics.read()
        curve = [float(r["consecutive_successes"]) for r in rows]
        sc = score(curve, SMOOTHING_WINDOW)
        result = {
            "schema_version": 1,
            "run_id": self.spec["run_id"],
            "config": self.spec["config"],
            "object": self.spec["object"]["name"],
            "seed": self.seed,
            "epochs": self.epoch,
            "env_steps": int(self.agent.frame),
            "wall_s": self.wall_s,
            "score": sc["score"],
            "smoothing_window": SMOOTHING_WINDOW,
            "final_consecutive_successes": sc["final_consecutive_successes"],
            "smoothed_final": sc["smoothed_final"],
            "auc_per_epoch": sc["auc_per_epoch"],
            "scene_hash": hashlib.sha256(self.scene_text().encode()).hexdigest(),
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
    import tactile

    try:
        import mujoco

        mj = mujoco.__version__
    except ImportError:
        mj = "missing"
    return {
        "tactile": tactile.__version__,
        "mujoco": mj,
        "torch": torch.__version__,
        "learner": learner_version(),
        "python": platform.python_version(),
    }


# ---------------------------------------------------------------------------------------------
# deterministic episodes


def _str_metadata(meta: dict[str, Any]) -> dict[str, str]:
    """MCAP metadata holds strings: JSON for anything that is not one."""
    return {k: v if isinstance(v, str) else json.dumps(clean(v), sort_keys=True) for k, v in meta.items()}


def _abort(recorder: Any) -> None:
    try:
        recorder.abort()
    except Exception:
        pass


def _recorder_class() -> Any:
    try:
        from tactile.episodes.recording import EpisodeRecorder
    except Exception:  # not written yet, or its dependencies are missing
        return None
    return EpisodeRecorder


def run_episodes(
    agent: Any,
    env: Any,
    episodes: int,
    *,
    seed: int,
    epoch: int,
    paths: RunPaths,
    record: bool,
    metadata: dict[str, Any],
    proto: Protocol,
    stop: StopFlag,
    first_index: int = 0,
) -> list[dict[str, Any]]:
    """Play ``episodes`` episodes with the mean action on batch-1 ``env``.

    Runs under forked torch/numpy/python RNG states, so training continues exactly as without
    evaluation. Records each episode to ``episodes/epoch-XXXXX-ep-YY.mcap`` when ``record`` and
    ``tactile.episodes.recording`` is available, and emits one ``episode`` line per recorded episode.
    Episode indices (``YY``) start at ``first_index``.
    """
    rec_cls = _recorder_class() if record else None
    if record and rec_cls is None:
        print("note: tactile.episodes.recording is not available; evaluation episodes are not recorded", file=sys.stderr)
    np_state, py_state = np.random.get_state(), random.getstate()
    out: list[dict[str, Any]] = []
    model = agent.model
    was_training = model.training
    model.eval()
    try:
        with torch.random.fork_rng(devices=[]), torch.no_grad():
            obs = np.asarray(env.reset(seed=seed), np.float32)
            default = model.get_default_rnn_state()
            for ep in range(first_index, first_index + episodes):
                if stop.set:
                    break
                rnn = [torch.zeros(s.shape[0], 1, s.shape[2]) for s in default] if default is not None else None
                recorder = None
                rel = None
                if rec_cls is not None:
                    paths.episodes.mkdir(parents=True, exist_ok=True)
                    p = paths.episodes / f"epoch-{epoch:05d}-ep-{ep:02d}.mcap"
                    rel = paths.rel(p)
                    try:
                        recorder = rec_cls(str(p), _str_metadata({**metadata, "epoch": epoch, "episode": ep}))
                    except Exception as e:
                        print(f"warning: recorder failed to open {p}: {e}", file=sys.stderr)
                        recorder = None
                ret, length, succ, dropped, finished = 0.0, 0, 0, False, False
                while length < MAX_EVAL_STEPS and not stop.set:
                    frame = env.frame(0) if recorder is not None else None
                    res = model({"is_train": False, "prev_actions": None, "obs": torch.from_numpy(obs), "rnn_states": rnn})
                    rnn = res["rnn_states"]
                    action = torch.clamp(res["mus"], -1.0, 1.0).numpy()
                    r = env.step(action)
                    length += 1
                    ret += float(r.reward[0])
                    succ = int(r.successes[0])
                    if recorder is not None:
                        # The errors this step's action led to (before any goal change).
                        frame = {**frame, "rot_error": float(r.rot_error[0]), "pos_error": float(r.pos_error[0])}
                        try:
                            recorder.add_step(
                                frame,
                                action[0],
                                {k: float(v[0]) for k, v in r.reward_terms.items()},
                                bool(r.goal_reached[0]),
                                bool(r.dropped[0]),
                            )
                        except Exception as e:
                            print(f"warning: recording step failed, episode not recorded: {e}", file=sys.stderr)
                            _abort(recorder)
                            recorder = None
                    obs = np.asarray(r.obs, np.float32)
                    if bool(r.terminated[0]) or bool(r.truncated[0]):
                        dropped = bool(r.dropped[0])
                        finished = True
                        break
                if recorder is not None:
                    try:
                        recorder.close()
                    except Exception as e:
                        print(f"warning: closing recording failed: {e}", file=sys.stderr)
                        rel = None
                else:
                    rel = None
                if not finished and stop.set:
                    if rel is not None:
                        (paths.root / rel).unlink(missing_ok=True)
                    break  # abandoned episode: not reported
                e = {"episode": ep, "consecutive_successes": float(succ), "return": ret, "length": length, "dropped": dropped}
                if rel is not None:
                    e["path"] = rel
                    proto.emit("episode", epoch=epoch, path=rel, consecutive_successes=float(succ))
                out.append(e)
    finally:
        np.random.set_state(np_state)
        random.setstate(py_state)
        model.train(was_training)
    return out


# ---------------------------------------------------------------------------------------------
# commands


def run_train(run_dir: Path, proto: Protocol, env_factory: EnvFactory | None = None) -> int:
    """The train command without the stdout plumbing (tests call it with a dummy env)."""
    paths = RunPaths(Path(run_dir))
    try:
        spec, cfg = read_spec(paths)
        check_writable(paths)
    except BadInput as e:
        proto.emit("error", message=str(e), kind="bad_input")
        return core.EXIT_BAD_INPUT
    stop = StopFlag()
    stop.install()
    try:
        factory = env_factory or default_env_factory()
        return Trainer(spec, cfg, paths, proto, factory, stop).run()
    except BadInput as e:
        proto.emit("error", message=str(e), kind="bad_input")
        return core.EXIT_BAD_INPUT
    except Exception as e:
        traceback.print_exc(file=sys.stderr)
        proto.emit("error", message=f"{type(e).__name__}: {e} (traceback on stderr)", kind="crash")
        return 1
    finally:
        stop.restore()


def main_train(args: Any, env_factory: EnvFactory | None = None) -> int:
    """``python -m tactile train --run-dir DIR``."""
    with protocol_stdout() as proto:
        return run_train(Path(args.run_dir), proto, env_factory)


def run_evaluate(run_dir: Path, episodes: int, record: bool, proto: Protocol, env_factory: EnvFactory | None = None) -> int:
    """Evaluate the latest checkpoint; prints ``episode`` lines then one summary JSON object."""
    paths = RunPaths(Path(run_dir))
    try:
        spec, cfg = read_spec(paths)
        found = checkpoint.load_latest(paths.checkpoints)
        if found is None:
            raise BadInput(f"no checkpoint in {paths.checkpoints}; train the run first (`python -m tactile train --run-dir {paths.root}`)")
        if record:
            check_writable(paths)
    except BadInput as e:
        proto.emit("error", message=str(e), kind="bad_input")
        return core.EXIT_BAD_INPUT
    stop = StopFlag()
    stop.install()
    try:
        _, st = found
        factory = env_factory or default_env_factory()
        seed = int(spec["seed"])
        torch.set_num_threads(cfg.torch_threads)
        env = make_env(factory, spec, 1, seed + EVAL_SEED_OFFSET)
        vec = BatchVecEnv(env, privileged=cfg.asymmetric_critic)
        # a batch-1 agent: only the model's weights and normalisers are used
        agent = build_agent(cfg, vec, num_envs=1, horizon=cfg.seq_length * cfg.num_minibatches, seed=seed)
        agent.set_weights(st["rl_games"])
        epoch = int(st["epoch"])
        meta = {"run_id": spec["run_id"], "config": spec["config"], "object": spec["object"], "seed": seed}
        # never overwrite the training run's episodes of this epoch: continue their numbering
        taken = [int(p.stem.rsplit("-", 1)[1]) for p in paths.episodes.glob(f"epoch-{epoch:05d}-ep-*.mcap")
                 if p.stem.rsplit("-", 1)[1].isdigit()] if paths.episodes.is_dir() else []
        first = max(taken) + 1 if taken else 0
        eps = run_episodes(agent, env, episodes, seed=seed + EVAL_SEED_OFFSET * (epoch + 1) + 17 + first, epoch=epoch, paths=paths,
                           record=record, metadata=meta, proto=proto, stop=stop, first_index=first)
        cs = [e["consecutive_successes"] for e in eps]
        summary = {
            "summary": "evaluation",
            "run_id": spec["run_id"],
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
    except BadInput as e:
        proto.emit("error", message=str(e), kind="bad_input")
        return core.EXIT_BAD_INPUT
    except Exception as e:
        traceback.print_exc(file=sys.stderr)
        proto.emit("error", message=f"{type(e).__name__}: {e} (traceback on stderr)", kind="crash")
        return 1
    finally:
        stop.restore()


def main_evaluate(args: Any, env_factory: EnvFactory | None = None) -> int:
    """``python -m tactile evaluate --run-dir DIR --episodes N [--record]``."""
    with protocol_stdout() as proto:
        return run_evaluate(Path(args.run_dir), int(args.episodes), bool(args.record), proto, env_factory)
