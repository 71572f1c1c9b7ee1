"""Sensing models (``task.tactile_encoding``, ``tactile_threshold``, ``tactile_range``,
``tactile_resolution``, ``tactile_latency``): what each encoding reports for known wrenches and
along a force ramp, at the threshold, at saturation and quantised, the same on numpy and torch;
then through the real environment with a ball resting on the hand, and delayed by k steps."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactile import _core
from tactile.shared import core
from tactile.sim.factory import make_batch_env
from tactile.sim.sensors import NORMAL_AXIS, normal_axes, sense

ENCODINGS = ["wrench6", "force3", "normal", "magnitude", "binary"]
NAMES = core.region_names()
AXES = normal_axes(NAMES)
QUIET = {"tactile_noise_force": 0.0, "tactile_noise_torque": 0.0}
"""The sensing without the transducer's noise, so that readings are the model's alone."""


def _wrench(force: list[float], torque: tuple[float, float, float] = (0.01, -0.02, 0.03), region: str = "FFdis") -> np.ndarray:
    """``[19, 6]``: ``force`` and ``torque`` on ``region``, nothing elsewhere."""
    w = np.zeros((core.NUM_REGIONS, 6))
    w[NAMES.index(region)] = [*force, *torque]
    return w


def test_the_normal_is_the_palmar_side_of_every_box():
    assert {NAMES[k]: int(a) for k, a in enumerate(AXES) if a != 1} == NORMAL_AXIS
    assert set(NORMAL_AXIS) <= set(NAMES)


def test_the_default_returns_the_wrench_itself():
    w = _wrench([1.0, 2.0, 3.0])
    assert sense(w, "wrench6", AXES) is w


@pytest.mark.parametrize("region", ["FFdis", "THdis", "MFpalm"])
def test_what_each_encoding_keeps(region):
    k = NAMES.index(region)
    a = int(AXES[k])
    f = [0.3, 0.4, 1.2]
    w = _wrench(f, region=region)
    mag = float(np.linalg.norm(f))
    out = {e: sense(w.copy(), e, AXES) for e in ENCODINGS}
    np.testing.assert_array_equal(out["wrench6"], w)
    np.testing.assert_array_equal(out["force3"][k], [*f, 0, 0, 0])
    np.testing.assert_array_equal(out["normal"][k], [f[a], 0, 0, 0, 0, 0])
    assert out["magnitude"][k, 0] == pytest.approx(mag) and not out["magnitude"][k, 1:].any()
    np.testing.assert_array_equal(out["binary"][k], [1, 0, 0, 0, 0, 0])
    for e in ENCODINGS:  # the other regions feel nothing
        assert not np.delete(out[e], k, axis=0).any(), e


def test_a_pull_reads_zero_on_the_normal_sensor():
    w = _wrench([0.0, -0.5, 0.2])  # FFdis: -y is outward, so this force pulls the skin
    assert sense(w, "normal", AXES)[NAMES.index("FFdis"), 0] == 0.0
    assert sense(w, "magnitude", AXES)[NAMES.index("FFdis"), 0] > 0.5


def test_binary_just_below_and_above_the_threshold():
    k = NAMES.index("FFdis")
    for threshold in (0.1, 0.5):
        below = sense(_wrench([0.0, threshold * 0.999, 0.0]), "binary", AXES, threshold=threshold)
        above = sense(_wrench([0.0, threshold * 1.001, 0.0]), "binary", AXES, threshold=threshold)
        at = sense(_wrench([0.0, threshold, 0.0]), "binary", AXES, threshold=threshold)
        assert below[k, 0] == 0.0 and at[k, 0] == 0.0 and above[k, 0] == 1.0
    # the threshold is on |F|, not on one component: 0.08 N on two axes is 0.113 N
    assert sense(_wrench([0.08, 0.08, 0.0]), "binary", AXES, threshold=0.1)[k, 0] == 1.0
    # range and resolution do not touch the switch's 0 and 1
    assert sense(_wrench([0.0, 3.0, 0.0]), "binary", AXES, 0.1, 0.5, 0.7)[k, 0] == 1.0


def test_saturation():
    k = NAMES.index("FFdis")
    w = _wrench([-7.0, 2.0, 12.0], torque=(0.5, -0.5, 0.1))
    np.testing.assert_array_equal(sense(w, "wrench6", AXES, range_=5.0)[k], [-5.0, 2.0, 5.0, 0.5, -0.5, 0.1])
    np.testing.assert_array_equal(sense(w, "force3", AXES, range_=5.0)[k], [-5.0, 2.0, 5.0, 0, 0, 0])
    assert sense(w, "magnitude", AXES, range_=5.0)[k, 0] == 5.0
    assert sense(w, "normal", AXES, range_=1.5)[k, 0] == 1.5
    assert sense(w, "normal", AXES, range_=5.0)[k, 0] == 2.0  # below the range: as it is


def test_quantisation():
    k = NAMES.index("FFdis")
    w = _wrench([0.12, 0.26, -0.34])
    q = sense(w, "wrench6", AXES, resolution=0.1)[k]
    np.testing.assert_allclose(q[:3], [0.1, 0.3, -0.3], atol=1e-12)
    np.testing.assert_array_equal(q[3:], w[k, 3:])  # torques are not quantised
    assert sense(w, "normal", AXES, resolution=0.1)[k, 0] == pytest.approx(0.3)
    assert sense(_wrench([0.0, 0.04, 0.0]), "normal", AXES, resolution=0.1)[k, 0] == 0.0  # below half a step
    # saturation first, then the range's code: 5.0 with 0.3 N steps is 17 steps, 5.1 N
    assert sense(_wrench([0.0, 9.0, 0.0]), "normal", AXES, range_=5.0, resolution=0.3)[k, 0] == pytest.approx(5.1)


def test_a_force_ramp_on_one_region():
    """A probe pressing FFdis with 0 to 2 N along its normal (and a tenth of that sideways): every
    encoding against the ramp, with a 1.5 N range and 0.25 N resolution."""
    k = NAMES.index("FFdis")
    ramp = np.linspace(0.0, 2.0, 81)
    w = np.zeros((len(ramp), core.NUM_REGIONS, 6))
    w[:, k, 1] = ramp
    w[:, k, 0] = 0.1 * ramp
    mag = np.hypot(ramp, 0.1 * ramp)
    normal = sense(w, "normal", AXES, range_=1.5, resolution=0.25)[:, k, 0]
    np.testing.assert_allclose(normal, np.round(np.minimum(ramp, 1.5) / 0.25) * 0.25)
    assert np.all(np.diff(normal) >= 0) and normal.max() == 1.5
    magnitude = sense(w, "magnitude", AXES)[:, k, 0]
    np.testing.assert_allclose(magnitude, mag)
    binary = sense(w, "binary", AXES, threshold=0.5)[:, k, 0]
    np.testing.assert_array_equal(binary, (mag > 0.5).astype(float))
    assert binary[mag < 0.5].sum() == 0 and binary[mag > 0.5].all()


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_torch_reads_what_numpy_reads(encoding):
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(3)
    w = rng.normal(0.0, 2.0, (4, core.NUM_REGIONS, 6))
    for kwargs in ({}, {"range_": 1.5, "resolution": 0.2, "threshold": 0.7}):
        ours = sense(w.copy(), encoding, AXES, **kwargs)
        theirs = sense(torch.as_tensor(w.copy()), encoding, AXES, **kwargs)
        np.testing.assert_allclose(theirs.numpy(), ours, atol=1e-12)


# ------------------------------------------------------------------------------------------------
# Through the environment.


def _rest(encoding: str, steps: int = 15, **task: object):
    """A tennis ball dropped on the still hand (zero actions, every region, noise off): the env."""
    env = make_batch_env({"name": "tennis"}, ["all"], 19, 2, 7, {**QUIET, "tactile_encoding": encoding, **task})
    for _ in range(steps):
        r = env.step(np.zeros((2, 20)))
    assert not r.extras["done"].any()
    return env, r.obs[:, env.base_dim :].reshape(2, core.NUM_REGIONS, 6)


def test_the_resting_ball_through_each_encoding():
    env, wrench6 = _rest("wrench6")
    w = env.wrench
    scale = env.cfg.tactile_force_scale
    touched = np.linalg.norm(w[..., :3], axis=-1) > 1e-3
    assert touched.any(), "the ball rests on no region"
    got = {"wrench6": wrench6}
    for e in ENCODINGS[1:]:
        other, got[e] = _rest(e)
        np.testing.assert_array_equal(other.wrench, w)  # the sensing model does not change the physics
    np.testing.assert_allclose(wrench6[..., :3], w[..., :3] * scale, rtol=1e-6)
    np.testing.assert_allclose(got["force3"][..., :3], w[..., :3] * scale, rtol=1e-6)
    assert not got["force3"][..., 3:].any()
    mag = np.linalg.norm(w[..., :3], axis=-1)
    np.testing.assert_allclose(got["magnitude"][..., 0], mag * scale, rtol=1e-6)
    np.testing.assert_array_equal(got["binary"][..., 0], (mag > env.cfg.tactile_threshold).astype(np.float32))
    normal = got["normal"][..., 0] / scale
    assert np.all(normal >= 0) and np.all(normal <= mag * (1 + 1e-6))
    # a ball resting on the palmar side presses along the normal: most of each loaded region's force
    loaded = mag > 0.05
    assert loaded.any()
    assert np.all(normal[loaded] > 0.5 * mag[loaded]), (normal[loaded], mag[loaded])
    for e in ENCODINGS[1:]:
        assert not got[e][..., 1:].any() or e == "force3", e


def test_saturated_and_quantised_readings_of_the_resting_ball():
    env, obs = _rest("magnitude", tactile_range=0.1, tactile_resolution=0.02)
    reading = obs[..., 0] / env.cfg.tactile_force_scale
    assert reading.max() == pytest.approx(0.1, abs=1e-6)
    np.testing.assert_allclose(reading / 0.02, np.round(reading / 0.02), atol=1e-4)


def _tactile(obs: np.ndarray, env) -> np.ndarray:
    return obs[:, env.base_dim :]


@pytest.mark.parametrize("k", [1, 3])
def test_a_delayed_sensor_reports_k_steps_late_and_resumes(k):
    args = ({"name": "tennis"}, ["all"], 19, 2, 5)
    now = make_batch_env(*args, {**QUIET})
    late = make_batch_env(*args, {**QUIET, "tactile_latency": k})
    rng = np.random.default_rng(1)
    first = _tactile(now.reset(5), now)
    np.testing.assert_array_equal(_tactile(late.reset(5), late), first)
    seen_now, seen_late = [first], [first]
    for t in range(24):
        a = rng.uniform(-0.3, 0.3, (2, 20))
        r_now, r_late = now.step(a), late.step(a)
        assert not r_now.extras["done"].any()
        np.testing.assert_array_equal(late.wrench, now.wrench)
        np.testing.assert_array_equal(r_late.obs[:, : late.base_dim], r_now.obs[:, : now.base_dim])
        seen_now.append(_tactile(r_now.obs, now))
        seen_late.append(_tactile(r_late.obs, late))
        if t == 12:  # a checkpoint round trip keeps the delayed readings
            state = late.get_state()
            late = make_batch_env(*args, {**QUIET, "tactile_latency": k})
            late.set_state(state)
    for t in range(len(seen_now)):
        np.testing.assert_array_equal(seen_late[t], seen_now[max(0, t - k)], err_msg=f"step {t}")
    assert any(np.abs(seen_now[t] - seen_now[t - 1]).max() > 0 for t in range(1, len(seen_now))), "the readings never change"


def test_a_delayed_sensor_restarts_at_the_new_episode():
    task = {**QUIET, "tactile_latency": 4, "goal_timeout_s": 0.3}  # 6 steps a goal: resets
    env = make_batch_env({"name": "tennis"}, ["all"], 19, 2, 5, task)
    env.reset(5)
    for _ in range(6):
        r = env.step(np.zeros((2, 20)))
    assert r.extras["done"].all()
    # the observation after the reset holds the new episode's first reading, not the old episode's
    np.testing.assert_allclose(_tactile(r.obs, env).reshape(2, 19, 6)[..., :3], env.wrench[..., :3] * env.cfg.tactile_force_scale)
    with pytest.raises(ValueError, match="without tactile latency"):
        env.set_state(make_batch_env({"name": "tennis"}, ["all"], 19, 2, 5, {**QUIET}).get_state())


def test_the_sensing_model_is_part_of_the_run_id():
    def run_id(**task: object) -> str:
        request = {"regions": ["FFdis"], "object": {"name": "tennis"}, "task": task}
        return str(json.loads(_core.build_spec_json(json.dumps(request)))["run_id"])

    base = run_id()
    assert base == run_id(tactile_encoding="wrench6", tactile_latency=0), "the defaults are the run without them"
    ids = {run_id(tactile_encoding=e) for e in ENCODINGS} | {run_id(tactile_latency=2), run_id(tactile_range=5.0)}
    assert len(ids) == len(ENCODINGS) + 2
    with pytest.raises(ValueError, match="did you mean `magnitude`"):
        run_id(tactile_encoding="magnitud")
