"""The learner: rl_games' recurrent PPO (``a2c_continuous``) configured for the tactile task.

Three things live here: ``LearnerConfig`` (the learner's settings, declared in the Rust core),
``rl_games_params`` (the rl_games parameter dict built from it), and ``BatchVecEnv`` (the
``rl_games`` ``IVecEnv`` adapter around a ``tactile.sim.batch.BatchEnv`` that also keeps the epoch
statistics the worker reports). ``build_agent`` constructs the agent through rl_games' own
``Runner`` and algorithm factory; the worker then drives it one epoch at a time
(``tactile.learn.train``).
"""

from __future__ import annotations

import contextlib
import sys
import tempfile
import time
from dataclasses import replace
from typing import Any

import numpy as np
import torch

from tactile.shared import core
from tactile.shared.settings import Settings
from tactile.shared.xp import astype, is_torch, to_host
from tactile.sim.batch import BatchEnv

CS_AVERAGING = 0.1
"""Weight of the newest finished episodes in the consecutive-successes running average
(IsaacGymEnvs ``av_factor``)."""


class LearnerConfig(Settings):
    """PPO-LSTM settings as the Rust core declares them (``tactile plan reference`` lists each with
    its default and source; docs/training.md compares them with IsaacGymEnvs' recipe)."""

    SECTION = "learner"

    @classmethod
    def study(cls) -> LearnerConfig:
        """The study's network size (Dense 1024, LSTM 512) with the other defaults."""
        return cls({"dense_units": core.STUDY_DENSE_UNITS, "lstm_units": core.STUDY_LSTM_UNITS})

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (stored in checkpoints)."""
        return self.as_dict()


def rl_games_params(
    cfg: LearnerConfig,
    *,
    num_envs: int,
    horizon: int,
    seed: int,
    env_info: dict[str, Any],
    vec_env: Any,
    train_dir: str,
    epochs: int = -1,
    device: str = "cpu",
) -> dict[str, Any]:
    """The rl_games ``params`` dict: ``obs -> norm -> Dense+ReLU -> LSTM -> (mu, value)``.

    rl_games semantics (``network_builder.A2CBuilder``): with ``rnn.before_mlp: False`` the
    ``mlp`` layers run first and the LSTM consumes their output; the heads read the LSTM output.
    ``separate: False`` shares the trunk between policy and value, as IsaacGymEnvs does.
    """
    config: dict[str, Any] = {
        "name": "tactile",
        "full_experiment_name": "tactile",
        "train_dir": train_dir,
        "env_name": "tactile",
        "env_info": env_info,
        "vec_env": vec_env,
        "device": "cuda:0" if device == "cuda" else "cpu",
        "ppo": True,
        "multi_gpu": False,
        "mixed_precision": False,
        "torch_compile": False,
        "normalize_input": cfg.normalize_input,
        "normalize_value": cfg.normalize_value,
        "normalize_advantage": cfg.normalize_advantage,
        "value_bootstrap": cfg.value_bootstrap,
        "reward_shaper": {"scale_value": cfg.reward_scale},
        "num_actors": num_envs,
        "gamma": cfg.gamma,
        "tau": cfg.tau,
        "learning_rate": cfg.learning_rate,
        "lr_schedule": None if cfg.lr_schedule == "constant" else cfg.lr_schedule,
        "schedule_type": cfg.lr_update,
        "kl_threshold": cfg.kl_threshold,
        "score_to_win": float("inf"),
        "max_epochs": epochs,  # only the linear lr schedule reads it (the worker owns the loop)
        "save_best_after": 2**62,
        "save_frequency": 0,
        "print_stats": False,
        "grad_norm": cfg.grad_norm,
        "entropy_coef": cfg.entropy_coef,
        "truncate_grads": cfg.truncate_grads,
        "e_clip": cfg.e_clip,
        "clip_value": cfg.clip_value,
        "horizon_length": horizon,
        "minibatch_size": num_envs * horizon // cfg.num_minibatches,
        "mini_epochs": cfg.mini_epochs,
        "critic_coef": cfg.critic_coef,
        "seq_length": cfg.seq_length,
        "bounds_loss_coef": cfg.bounds_loss_coef,
        "zero_rnn_on_done": True,
        "clip_actions": True,
    }
    if cfg.asymmetric_critic:
        config["central_value_config"] = {
            "minibatch_size": num_envs * horizon // cfg.critic_minibatches,
            "mini_epochs": cfg.mini_epochs,
            "learning_rate": cfg.learning_rate,
            "kl_threshold": cfg.kl_threshold,
            "clip_value": cfg.clip_value,
            "normalize_input": cfg.normalize_input,
            "truncate_grads": cfg.truncate_grads,
            "grad_norm": cfg.grad_norm,
            "e_clip": cfg.e_clip,
            "network": {"name": "actor_critic", "central_value": True, "mlp": _mlp(cfg), "rnn": _rnn(cfg)},
        }
    config.update(dict(cfg.extra))
    return {
        # rl_games seeds numpy with it (needs < 2**32); build_agent re-seeds everything from the full seed
        "seed": seed % 2**32,
        "torch_threads": cfg.torch_threads,
        "algo": {"name": "a2c_continuous"},
        "model": {"name": "continuous_a2c_logstd"},
        "network": {
            "name": "actor_critic",
            "separate": False,
            "space": {
                "continuous": {
                    "mu_activation": "None",
                    "sigma_activation": "None",
                    "mu_init": {"name": "default"},
                    "sigma_init": {"name": "const_initializer", "val": cfg.sigma_init},
                    "fixed_sigma": True,
                }
            },
            "mlp": _mlp(cfg),
            "rnn": _rnn(cfg),
        },
        "config": config,
    }


def _mlp(cfg: LearnerConfig) -> dict[str, Any]:
    """The Dense+ReLU layer after the input (study: "an additional hidden layer after the inputs")."""
    return {
        "units": [cfg.dense_units],
        "activation": "relu",
        "d2rl": False,
        "initializer": {"name": "default"},
        "regularizer": {"name": "None"},
    }


def _rnn(cfg: LearnerConfig) -> dict[str, Any]:
    """The LSTM, after the dense layer (``before_mlp: False``)."""
    return {
        "name": "lstm",
        "units": cfg.lstm_units,
        "layers": cfg.lstm_layers,
        "before_mlp": False,
        "layer_norm": cfg.lstm_layer_norm,
    }


class EpochStats:
    """Per-epoch statistics over the steps one epoch plays, plus the running averages."""

    def __init__(self, num_envs: int) -> None:
        self.consecutive_successes = 0.0
        """IsaacGymEnvs running average over finished episodes (``av`` = 0.1), updated each step."""
        self.ep_return = np.zeros(num_envs, np.float64)
        """Unscaled return of each environment's current episode."""
        self.clear()

    def clear(self) -> None:
        """Forget this epoch's sums (not the running average or the open episodes)."""
        self.steps = 0
        self.term_sums: dict[str, float] = {}
        self.finished_successes: list[int] = []
        self.finished_returns: list[float] = []
        self.finished_dropped = 0

    def update(self, r: Any) -> None:
        """Fold in one ``StepResult`` (numpy or on a device: these few ``[N]`` arrays come to the host)."""
        r = replace(r, obs=None, extras={}).host()
        n = len(r.reward)
        self.steps += n
        for k, v in r.reward_terms.items():
            self.term_sums[k] = self.term_sums.get(k, 0.0) + float(np.sum(v, dtype=np.float64))
        self.ep_return += r.reward
        done = np.asarray(r.terminated) | np.asarray(r.truncated)
        if done.any():
            idx = np.flatnonzero(done)
            succ = np.asarray(r.successes)[idx]
            self.consecutive_successes = CS_AVERAGING * float(succ.sum()) / len(idx) + (1.0 - CS_AVERAGING) * self.consecutive_successes
            self.finished_successes.extend(int(s) for s in succ)
            self.finished_returns.extend(float(x) for x in self.ep_return[idx])
            self.finished_dropped += int(np.sum(np.asarray(r.dropped)[idx]))
            self.ep_return[idx] = 0.0

    def summary(self) -> dict[str, Any]:
        """The epoch's numbers for ``metrics.jsonl``."""
        n = len(self.finished_successes)
        out: dict[str, Any] = {
            "consecutive_successes": self.consecutive_successes,
            "consecutive_successes_mean": (sum(self.finished_successes) / n) if n else None,
            "episodes_finished": n,
            "success_rate": (sum(1 for s in self.finished_successes if s > 0) / n) if n else None,
            "drop_rate": (self.finished_dropped / n) if n else None,
            "episode_return": (sum(self.finished_returns) / n) if n else None,
        }
        for k in sorted(self.term_sums):
            out[f"reward_{k}"] = self.term_sums[k] / max(self.steps, 1)
        return out

    def state(self) -> dict[str, Any]:
        """For checkpoints (at epoch boundaries only the running parts matter)."""
        return {"consecutive_successes": self.consecutive_successes, "ep_return": self.ep_return.copy()}

    def load(self, state: dict[str, Any]) -> None:
        """Restore ``state()``."""
        self.consecutive_successes = float(state["consecutive_successes"])
        self.ep_return = np.array(state["ep_return"], np.float64)
        self.clear()


class EpochAbandoned(Exception):
    """Raised inside a rollout to abandon the epoch (a signal arrived and nothing is lost)."""


class BatchVecEnv:
    """rl_games ``IVecEnv`` over a ``BatchEnv``: dones = terminated | truncated, ``infos["time_outs"]``
    = truncations (for rl_games' value bootstrap). numpy in and out on the CPU backend; on the warp
    backend torch tensors on the env's device in and out, which rl_games then keeps there (its
    ``is_tensor_obses``: actions are not copied to the host)."""

    def __init__(self, env: BatchEnv, privileged: bool = False) -> None:
        from rl_games.common.ivecenv import IVecEnv  # noqa: F401  (interface documented there)

        self.env = env
        self.privileged = privileged
        """Return ``{"obs", "states"}`` with the env's privileged state (asymmetric critic)."""
        self.stats = EpochStats(env.num_envs)
        self.step_time = 0.0
        """Seconds spent inside ``env.step`` since the last ``clear``."""
        self.abandon: Any = None
        """Optional ``() -> bool``, asked before each step: true raises ``EpochAbandoned``."""
        self.on_device = False
        """The env returns torch tensors (the warp backend): set from its observations."""

    # IVecEnv
    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, dict[str, Any]]:
        if self.abandon is not None and self.abandon():
            raise EpochAbandoned()
        t0 = time.perf_counter()
        if not is_torch(actions):
            actions = np.asarray(actions, np.float32)
        elif not self.on_device:  # rl_games' actions for a numpy env (it copies them itself otherwise)
            actions = to_host(actions).astype(np.float32)
        r = self.env.step(actions)
        self.step_time += time.perf_counter() - t0
        self.stats.update(r)
        done = astype(r.terminated | r.truncated, "uint8")
        time_outs = astype(r.truncated & ~r.terminated, "uint8")
        return self._obs(r.obs), astype(r.reward, "float32"), done, {"time_outs": time_outs}

    def _obs(self, obs: Any) -> Any:
        obs = astype(obs, "float32")
        self.on_device = is_torch(obs)
        return {"obs": obs, "states": self.env.privileged_state()} if self.privileged else obs

    def reset(self, seed: int | None = None) -> Any:
        return self._obs(self.env.reset(seed))

    def get_number_of_agents(self) -> int:
        return 1

    def has_action_masks(self) -> bool:
        return False

    def seed(self, seed: int) -> None:
        pass

    def set_train_info(self, env_frames: Any, *args: Any, **kwargs: Any) -> None:
        pass

    def get_env_info(self) -> dict[str, Any]:
        from gymnasium import spaces

        info = {
            "observation_space": spaces.Box(-np.inf, np.inf, (self.env.obs_dim,), np.float32),
            "action_space": spaces.Box(-1.0, 1.0, (self.env.action_dim,), np.float32),
            "agents": 1,
            "value_size": 1,
        }
        if self.privileged:
            info["state_space"] = spaces.Box(-np.inf, np.inf, (self.env.state_dim,), np.float32)
        return info

    def get_env_state(self) -> dict[str, Any]:
        return {"env": self.env.get_state(), "stats": self.stats.state()}

    def set_env_state(self, state: dict[str, Any] | None) -> None:
        if state is None:
            return
        self.env.set_state(state["env"])
        self.stats.load(state["stats"])


class _NullWriter:
    """Swallows rl_games' TensorBoard calls (the worker writes its own metrics)."""

    def add_scalar(self, *args: Any, **kwargs: Any) -> None:
        pass

    def flush(self) -> None:
        pass

    def close(self) -> None:
        pass


def build_agent(cfg: LearnerConfig, vec_env: BatchVecEnv, *, num_envs: int, horizon: int, seed: int, epochs: int = -1, device: str = "cpu") -> Any:
    """An rl_games ``A2CAgent`` built by rl_games' ``Runner`` and algorithm factory.

    Compile off, ``cfg.torch_threads`` threads, rl_games' printing sent to stderr, its
    TensorBoard writer closed (its scratch folder is a temporary directory that is removed).
    Seeds torch/numpy/python from ``seed`` before the network is initialised. ``device`` is the
    run's ``task.device``: ``cuda`` puts the networks and rollout buffers on the first GPU.
    """
    if device == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("task.device = 'cuda' but torch finds no CUDA device; `tactile doctor` shows what is missing, or set task.device = 'cpu'")
    from rl_games.torch_runner import Runner

    scratch = tempfile.TemporaryDirectory(prefix="tactile-rlg-")
    params = rl_games_params(
        cfg, num_envs=num_envs, horizon=horizon, seed=seed, env_info=vec_env.get_env_info(), vec_env=vec_env,
        train_dir=scratch.name, epochs=epochs, device=device,
    )
    with contextlib.redirect_stdout(sys.stderr):
        runner = Runner()
        # load_config, not load: load() deep-copies the params, which would copy the env
        runner.load_config(params=params)
        seed_everything(seed)
        agent = runner.algo_factory.create("a2c_continuous", base_name="run", params=runner.params)
    torch.set_num_threads(cfg.torch_threads)
    if getattr(agent, "writer", None) is not None:
        agent.writer.close()
    agent.writer = _NullWriter()
    agent._tactile_scratch = scratch  # removed with the agent
    if agent.vec_env is not vec_env:
        raise RuntimeError("rl_games did not keep the given vec_env")
    return agent


def seed_everything(seed: int) -> None:
    """Seed torch, numpy's global generator and python's ``random``."""
    import random

    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)


def learner_version() -> str:
    """``rl_games x.y.z``."""
    import importlib.metadata

    try:
        return f"rl_games {importlib.metadata.version('rl-games')}"
    except importlib.metadata.PackageNotFoundError:
        return "rl_games unknown"
