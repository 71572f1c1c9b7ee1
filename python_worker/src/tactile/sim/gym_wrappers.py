"""The Gymnasium faces of the batched environment (``tactile.sim.env.TactileBatchEnv``, built by
``tactile.sim.factory.make_batch_env``).

``TactileVectorEnv`` is a ``gymnasium.vector.VectorEnv`` (same-step autoreset) and
``ShadowHandReorientEnv`` a single ``gymnasium.Env``, registered as ``tactile/ShadowHandReorient-v0``
when this module is imported.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from tactile.shared import core
from tactile.shared.xp import to_host
from tactile.sim import constants as C
from tactile.sim.env import TactileBatchEnv
from tactile.sim.factory import make_batch_env


def _object_arg(obj: str | dict[str, Any]) -> dict[str, Any]:
    return {"name": obj} if isinstance(obj, str) else dict(obj)


def _regions_arg(regions: str | list[str] | None) -> list[str]:
    if regions is None:
        return []
    if isinstance(regions, str):
        return [r.strip() for r in regions.split(",") if r.strip()]
    return list(regions)


def _obs_space(env: TactileBatchEnv) -> gymnasium.spaces.Box:
    bound = env.cfg.clip_obs if env.cfg.clip_obs > 0 else np.inf
    return gymnasium.spaces.Box(-bound, bound, (env.obs_dim,), np.float32)


class TactileVectorEnv(gymnasium.vector.VectorEnv):
    """``gymnasium.vector.VectorEnv`` over ``TactileBatchEnv`` (same-step autoreset; the finished
    episode's last observation is in ``infos["final_obs"]`` where ``infos["_final_obs"]``)."""

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        object: str | dict[str, Any] = core.DEFAULT_OBJECT,
        regions: str | list[str] | None = "all",
        num_envs: int = 4,
        tactile_slots: int | None = None,
        seed: int = 0,
        task_overrides: dict[str, Any] | None = None,
    ) -> None:
        regs = _regions_arg(regions)
        slots = len(core.resolve_regions(regs)) if tactile_slots is None else tactile_slots
        self.batch = make_batch_env(_object_arg(object), regs, slots, num_envs, seed, task_overrides)
        self.num_envs = num_envs
        self.single_observation_space = _obs_space(self.batch)
        self.single_action_space = gymnasium.spaces.Box(-1.0, 1.0, (C.NUM_ACTIONS,), np.float32)
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, num_envs)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        return to_host(self.batch.reset(seed)), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        r = self.batch.step(actions).host()
        done = r.terminated | r.truncated
        infos: dict[str, Any] = {
            "successes": r.successes,
            "goal_reached": r.goal_reached,
            "rot_error": r.rot_error,
            "pos_error": r.pos_error,
            **{f"reward_{k}": v for k, v in r.reward_terms.items()},
        }
        if done.any():
            infos["final_obs"] = r.extras["final_obs"]
            infos["_final_obs"] = done
        return r.obs, r.reward, r.terminated, r.truncated, infos


class ShadowHandReorientEnv(gymnasium.Env):
    """One tactile Shadow Hand environment as a ``gymnasium.Env`` (``tactile/ShadowHandReorient-v0``).

    ``object``: catalog name or run-spec object dict; ``regions``: region/group names (list or
    comma-separated); ``tactile_slots``: defaults to the number of active regions.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        object: str | dict[str, Any] = core.DEFAULT_OBJECT,
        regions: str | list[str] | None = "all",
        tactile_slots: int | None = None,
        task_overrides: dict[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        regs = _regions_arg(regions)
        slots = len(core.resolve_regions(regs)) if tactile_slots is None else tactile_slots
        self.batch = make_batch_env(_object_arg(object), regs, slots, 1, 0, task_overrides)
        self.observation_space = _obs_space(self.batch)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (C.NUM_ACTIONS,), np.float32)
        self.render_mode = render_mode
        self._np_random = self.batch.rng

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        obs = to_host(self.batch.reset(seed))
        self._np_random = self.batch.rng
        return obs[0], {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        r = self.batch.step(np.asarray(action, dtype=np.float64).reshape(1, -1)).host()
        done = bool(r.terminated[0] or r.truncated[0])
        obs = r.extras["final_obs"][0] if done else r.obs[0]
        info = {
            "successes": int(r.successes[0]),
            "goal_reached": bool(r.goal_reached[0]),
            "dropped": bool(r.dropped[0]),
            "rot_error": float(r.rot_error[0]),
            "pos_error": float(r.pos_error[0]),
            "reward_terms": {k: float(v[0]) for k, v in r.reward_terms.items()},
        }
        return obs, float(r.reward[0]), bool(r.terminated[0]), bool(r.truncated[0]), info


ENV_ID = "tactile/ShadowHandReorient-v0"
if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="tactile.sim.gym_wrappers:ShadowHandReorientEnv")
