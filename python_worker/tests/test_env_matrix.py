"""Every physics × touch mode × observation space builds and steps (as MuJoCo Playground's
environment test runs every registered environment): shapes of the observation, the critic's state,
the reward and the region wrenches, all finite, through a same-step auto-reset. MuJoCo Warp runs on
its CPU device (``TACTILE_WARP_DEVICE`` picks another) where it is installed; ``touch = "object"``
reads the host contact list and is refused on Warp (``tests/test_warp.py`` checks the refusal)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from tactile.shared import core
from tactile.shared.settings import choices
from tactile.shared.xp import to_host
from tactile.sim import task as T
from tactile.sim.factory import make_batch_env

N, STEPS, SLOTS = 2, 3, 5
COMBOS = [
    (physics, touch, obs)
    for physics in choices("task", "physics")
    for touch in choices("task", "touch")
    for obs in choices("task", "obs_space")
    if not (physics == "warp" and touch == "object")
]


def _finite(x: object) -> bool:
    return bool(np.isfinite(np.asarray(to_host(x), dtype=np.float64)).all())


@pytest.mark.parametrize(("physics", "touch", "obs_space"), COMBOS, ids=["-".join(c) for c in COMBOS])
def test_every_physics_touch_and_observation_space_builds_and_steps(physics: str, touch: str, obs_space: str) -> None:
    task = {"physics": physics, "touch": touch, "obs_space": obs_space, "goal_timeout_s": 0.1}
    if physics == "warp":
        pytest.importorskip("mujoco_warp", reason="MuJoCo Warp is installed by `tactile setup` (requirements.txt)")
        task["device"] = os.environ.get("TACTILE_WARP_DEVICE", "cpu")
    env = make_batch_env({"name": "tennis"}, ["fingertips"], SLOTS, N, 0, task)
    obs_dim = T.obs_dim(obs_space, SLOTS)
    obs = env.reset(1)
    assert tuple(obs.shape) == (N, obs_dim) and _finite(obs)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (STEPS, N, 20)).astype(np.float32)
    done = np.zeros(N, dtype=bool)
    for a in actions:
        r = env.step(a).host()
        assert r.obs.shape == (N, obs_dim) and r.obs.dtype == np.float32 and _finite(r.obs)
        assert r.reward.shape == (N,) and _finite(r.reward)
        assert all(v.shape == (N,) and _finite(v) for v in r.reward_terms.values())
        state = to_host(env.privileged_state())
        assert state.shape == (N, T.state_dim()) and _finite(state)
        assert tuple(env.wrench.shape) == (N, core.NUM_REGIONS, 6) and _finite(env.wrench)
        done |= r.terminated | r.truncated
    assert done.all(), "the 0.1 s goal timeout ends every episode within the steps: the auto-reset ran"
    frame = env.frame(N - 1)
    assert frame["region_wrench"].shape == (core.NUM_REGIONS, 6) and _finite(frame["region_pos"])


SENSING = [(physics, encoding) for physics in choices("task", "physics") for encoding in choices("task", "tactile_encoding")]


@pytest.mark.parametrize(("physics", "encoding"), SENSING, ids=["-".join(c) for c in SENSING])
def test_every_physics_and_sensing_model_builds_and_steps(physics: str, encoding: str) -> None:
    """Each encoding with saturation, quantisation and a 2-step latency through a same-step
    auto-reset: finite observations, the slots each encoding leaves 0 are 0."""
    task = {"physics": physics, "goal_timeout_s": 0.1, "tactile_encoding": encoding, "tactile_latency": 2, "tactile_range": 5.0, "tactile_resolution": 0.01}
    if physics == "warp":
        pytest.importorskip("mujoco_warp", reason="MuJoCo Warp is installed by `tactile setup` (requirements.txt)")
        task["device"] = os.environ.get("TACTILE_WARP_DEVICE", "cpu")
    env = make_batch_env({"name": "tennis"}, ["fingertips"], SLOTS, N, 0, task)
    env.reset(1)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (STEPS, N, 20)).astype(np.float32)
    done = np.zeros(N, dtype=bool)
    for a in actions:
        r = env.step(a).host()
        assert _finite(r.obs)
        tac = r.obs[:, env.base_dim :].reshape(N, SLOTS, 6)
        if encoding in ("normal", "magnitude", "binary"):
            assert not tac[..., 1:].any() and (tac[..., 0] >= 0).all()
        if encoding == "force3":
            assert not tac[..., 3:].any()
        if encoding == "binary":
            assert set(np.unique(tac).tolist()) <= {0.0, 1.0}
        done |= r.terminated | r.truncated
    assert done.all()
    state = env.get_state()
    assert np.asarray(state["tactile_history"]).shape == (2, N, core.NUM_REGIONS, 6)
