"""A tiny deterministic stand-in for the tactile batch env, for fast trainer tests.

``DummyBatchEnv`` implements ``tactile.sim.batch.BatchEnv``: each environment shows a hidden target
vector in its observation and is rewarded for copying it into the first ``target_dim`` action
components. Close enough counts as a reached goal (a new target is drawn), far off counts as a
drop (the episode terminates), and a goal not reached within ``goal_steps`` times out (truncated).
Same-step auto-reset, named reward terms, and exact ``get_state``/``set_state`` as the real env.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from tactile.shared import core
from tactile.sim.batch import StepResult


class DummyBatchEnv:
    """A learnable copy-the-target task with the BatchEnv interface."""

    def __init__(
        self,
        num_envs: int,
        seed: int = 0,
        obs_dim: int = 16,
        action_dim: int = 20,
        target_dim: int = 4,
        goal_steps: int = 12,
        success_tolerance: float = 0.04,
        drop_threshold: float = 1.2,
        max_successes: int = 50,
    ) -> None:
        assert obs_dim >= 2 * target_dim + 1 and action_dim >= target_dim
        self.num_envs = num_envs
        self.obs_dim = obs_dim
        self.action_dim = action_dim
        self.target_dim = target_dim
        self.goal_steps = goal_steps
        self.success_tolerance = success_tolerance
        self.drop_threshold = drop_threshold
        self.max_successes = max_successes
        self._rng = np.random.default_rng(seed)
        self._target = np.zeros((num_envs, target_dim), np.float32)
        self._last = np.zeros((num_envs, action_dim), np.float32)
        self._goal_t = np.zeros(num_envs, np.int64)
        self._successes = np.zeros(num_envs, np.int64)
        self._err = np.zeros(num_envs, np.float32)

    # -- BatchEnv -------------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Reset every environment (re-seeding the generator when ``seed`` is given)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._reset_envs(np.ones(self.num_envs, bool))
        return self._obs()

    def step(self, actions: np.ndarray) -> StepResult:
        """One control step; finished environments are reset in the same call."""
        a = np.clip(np.asarray(actions, np.float32).reshape(self.num_envs, self.action_dim), -1.0, 1.0)
        err = np.mean((a[:, : self.target_dim] - self._target) ** 2, axis=1).astype(np.float32)
        self._err = err
        self._last = a
        self._goal_t += 1
        goal = err < self.success_tolerance
        dropped = err > self.drop_threshold
        goal &= ~dropped
        self._successes += goal
        terms = {
            "dist": (-1.0 * err).astype(np.float32),
            "action": (-0.01 * np.sum(a**2, axis=1)).astype(np.float32),
            "success": (5.0 * goal).astype(np.float32),
            "drop": (-5.0 * dropped).astype(np.float32),
        }
        reward = sum(terms.values()).astype(np.float32)
        successes = self._successes.copy()
        terminated = dropped | (self._successes >= self.max_successes)
        truncated = ~terminated & ~goal & (self._goal_t >= self.goal_steps)
        # new goal after a success
        if goal.any():
            self._target[goal] = self._rng.uniform(-0.8, 0.8, (int(goal.sum()), self.target_dim)).astype(np.float32)
            self._goal_t[goal] = 0
        done = terminated | truncated
        self._reset_envs(done)
        return StepResult(
            obs=self._obs(),
            reward=reward,
            terminated=terminated,
            truncated=truncated,
            reward_terms=terms,
            successes=successes,
            goal_reached=goal,
            dropped=dropped,
            rot_error=err.copy(),
            pos_error=np.zeros(self.num_envs, np.float32),
        )

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue exactly."""
        return {
            "rng": copy.deepcopy(self._rng.bit_generator.state),
            "target": self._target.copy(),
            "last": self._last.copy(),
            "goal_t": self._goal_t.copy(),
            "successes": self._successes.copy(),
            "err": self._err.copy(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Continue from ``get_state``'s output."""
        self._rng.bit_generator.state = copy.deepcopy(state["rng"])
        self._target = state["target"].copy()
        self._last = state["last"].copy()
        self._goal_t = state["goal_t"].copy()
        self._successes = state["successes"].copy()
        self._err = state["err"].copy()

    def frame(self, index: int) -> dict[str, Any]:
        """A synthetic frame with every key a recorder needs (``make_frame``)."""
        return make_frame(int(self._goal_t[index]), np.random.default_rng(index))

    def scene_xml(self) -> str:
        """A placeholder scene."""
        return "<mujoco model='dummy'/>"

    # -- internals ------------------------------------------------------------------------------

    def _reset_envs(self, mask: np.ndarray) -> None:
        n = int(mask.sum())
        if n == 0:
            return
        self._target[mask] = self._rng.uniform(-0.8, 0.8, (n, self.target_dim)).astype(np.float32)
        self._last[mask] = 0.0
        self._goal_t[mask] = 0
        self._successes[mask] = 0

    @property
    def state_dim(self) -> int:
        return self.obs_dim + self.target_dim

    def privileged_state(self) -> np.ndarray:
        """The observation plus the last error components (what a critic could know)."""
        return np.concatenate([self._obs(), self._last[:, : self.target_dim] - self._target], axis=1).astype(np.float32)

    def _obs(self) -> np.ndarray:
        obs = np.zeros((self.num_envs, self.obs_dim), np.float32)
        k = self.target_dim
        obs[:, :k] = self._target
        obs[:, k : 2 * k] = self._last[:, :k]
        obs[:, 2 * k] = self._goal_t / self.goal_steps
        return obs


def make_dummy_batch_env(object_spec: dict, regions: list[str], tactile_slots: int, num_envs: int, seed: int, task: object) -> DummyBatchEnv:
    """Same signature as ``tactile.sim.factory.make_batch_env`` (the task settings do not apply)."""
    return DummyBatchEnv(num_envs=num_envs, seed=seed)


# -- helpers shared by the trainer tests ----------------------------------------------------------

FAST_LEARNER = {"dense_units": 32, "lstm_units": 32}
"""A tiny network so tests run in seconds."""


def make_spec(
    run_id: str | None = None,
    *,
    epochs: int = 4,
    num_envs: int = 4,
    horizon: int = 16,
    checkpoint_every: int = 2,
    eval_every: int = 0,
    eval_episodes: int = 1,
    seed: int = 3,
    learner: dict | None = None,
    task: dict | None = None,
    regions: tuple[str, ...] = ("FFdis", "THdis"),
) -> dict:
    """A valid spec.json payload, built by the Rust core as the orchestrator builds one (its
    ``run_id`` the content's; another ``run_id`` makes a spec the core refuses as edited)."""
    import json

    from tactile import _core

    request = {
        "sweep": "tests",
        "regions": list(regions),
        "tactile_slots": 5,
        "object": {"name": "tennis"},
        "seed": seed,
        "budget": {
            "epochs": epochs,
            "num_envs": num_envs,
            "horizon": horizon,
            "checkpoint_every": checkpoint_every,
            "eval_every": eval_every,
            "eval_episodes": eval_episodes,
        },
        "task": dict(task or {}),
        "learner": dict(FAST_LEARNER if learner is None else learner),
    }
    spec = json.loads(_core.build_spec_json(json.dumps(request)))
    if run_id is not None:
        spec["run_id"] = run_id
    return spec


def write_spec(run_dir, spec: dict) -> None:
    """Write ``spec`` as ``run_dir/spec.json``."""
    import json
    from pathlib import Path

    Path(run_dir).mkdir(parents=True, exist_ok=True)
    (Path(run_dir) / "spec.json").write_text(json.dumps(spec, indent=2))


WORKER_SNIPPET = """
import sys, types
sys.path.insert(0, {tests!r})
from dummy_env import make_dummy_batch_env
from tactile.learn.train import main_train
sys.exit(main_train(types.SimpleNamespace(run_dir={run_dir!r}), env_factory=make_dummy_batch_env))
"""
"""``python -c`` program: the real train command with the dummy env injected."""


def worker_command(run_dir) -> list[str]:
    """argv of a worker subprocess on the dummy env."""
    import sys
    from pathlib import Path

    tests = str(Path(__file__).resolve().parent)
    return [sys.executable, "-c", WORKER_SNIPPET.format(tests=tests, run_dir=str(run_dir))]


def protocol_lines(stdout: str) -> list[dict]:
    """Parse stdout; every line must be JSON (the protocol)."""
    import json

    return [json.loads(line) for line in stdout.splitlines() if line.strip()]

# -- synthetic frames (what ``tactile.sim.env`` returns from ``frame``) ---------------------------

REGIONS = core.region_names()
JOINTS = (
    ["robot0:WRJ1", "robot0:WRJ0"]
    + [f"robot0:{f}J{i}" for f in ("FF", "MF", "RF") for i in (3, 2, 1, 0)]
    + [f"robot0:LFJ{i}" for i in (4, 3, 2, 1, 0)]
    + [f"robot0:THJ{i}" for i in (4, 3, 2, 1, 0)]
)
BODIES = (
    ["robot0:forearm", "robot0:wrist", "robot0:palm"]
    + [f"robot0:{f}{p}" for f in ("ff", "mf", "rf") for p in ("knuckle", "proximal", "middle", "distal")]
    + ["robot0:lfmetacarpal"]
    + [f"robot0:lf{p}" for p in ("knuckle", "proximal", "middle", "distal")]
    + [f"robot0:th{p}" for p in ("base", "proximal", "hub", "middle", "distal")]
)
DT = 0.05
"""Seconds per control step."""


def unit_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1  # w >= 0, as MuJoCo usually reports
    return q


def make_frame(step: int, rng: np.random.Generator, shape: str = "sphere") -> dict:
    """A frame as the environment builds it (random but realistic shapes and magnitudes)."""
    active = np.zeros(len(REGIONS), dtype=bool)
    active[[0, 16]] = True  # FFdis, THdis sensed
    wrench = np.zeros((len(REGIONS), 6))
    touching = rng.random(len(REGIONS)) < 0.4
    wrench[touching, :3] = rng.normal(scale=1.5, size=(touching.sum(), 3))
    wrench[touching, 3:] = rng.normal(scale=0.01, size=(touching.sum(), 3))
    size = {"sphere": [0.035, 0, 0], "ellipsoid": [0.0306, 0.0306, 0.0459], "box": [0.0282] * 3}
    return {
        "time": (step + 1) * DT,
        "step": step,
        "joint_names": list(JOINTS),
        "qpos": rng.uniform(-0.5, 1.5, size=24),
        "ctrl": rng.uniform(-0.5, 1.5, size=20),
        "object_pos": np.array([1.0, 0.87, 0.17]) + rng.normal(scale=0.01, size=3),
        "object_quat": unit_quats(rng, 1)[0],
        "target_pos": np.array([1.0, 0.87, 0.2]),
        "target_quat": unit_quats(rng, 1)[0],
        "region_names": list(REGIONS),
        "active": active,
        "region_wrench": wrench,
        "region_pos": np.array([1.0, 0.9, 0.15]) + rng.normal(scale=0.03, size=(19, 3)),
        "region_quat": unit_quats(rng, 19),
        "body_names": list(BODIES),
        "body_pos": np.array([1.0, 0.9, 0.15]) + rng.normal(scale=0.05, size=(len(BODIES), 3)),
        "body_quat": unit_quats(rng, len(BODIES)),
        "object_shape": shape,
        "object_size": np.array(size[shape], dtype=float),
        "rot_error": float(rng.uniform(0, 3)),
        "pos_error": float(rng.uniform(0, 0.05)),
    }
