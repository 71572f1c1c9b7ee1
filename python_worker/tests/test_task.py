"""Task configuration, reward terms, success and drop logic, rotation error, observation sizes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tactile.shared import quat
from tactile.sim import task as T
from tactile.sim.task import TaskConfig


def test_defaults_match_the_cited_values():
    c = TaskConfig()
    assert c.substeps(0.002) == 25
    assert c.goal_timeout_steps() == 160
    assert c.success_tolerance == 0.1
    assert (c.dist_reward_scale, c.rot_reward_scale, c.action_penalty_scale) == (10.0, 1.0, 0.0002)
    assert (c.success_bonus, c.fall_penalty, c.fall_distance) == (250.0, 50.0, 0.24)
    assert c.max_consecutive_successes == 50
    assert c.position_tolerance == 0.0, "success is the rotation alone (IsaacGymEnvs), position is in the reward"
    assert c.touch == "skin" and c.tactile_noise_force > 0, "the study adds zero-mean Gaussian noise"


def test_overrides_and_their_errors():
    c = TaskConfig.from_overrides({"success_tolerance": 0.4, "max_consecutive_successes": 3, "mass_range": [0.9, 1.1]})
    assert c.success_tolerance == 0.4 and c.max_consecutive_successes == 3 and c.mass_range == [0.9, 1.1]
    assert TaskConfig.from_overrides({"fall_penalty": 10}).fall_penalty == 10.0  # int for float is fine
    with pytest.raises(ValueError, match="did you mean `success_tolerance`"):
        TaskConfig.from_overrides({"succes_tolerance": 0.1})
    with pytest.raises(ValueError, match="expects a number"):
        TaskConfig.from_overrides({"success_tolerance": "0.1"})
    with pytest.raises(ValueError, match="expects an integer"):
        TaskConfig.from_overrides({"max_consecutive_successes": True})
    with pytest.raises(ValueError, match="expects true or false"):
        TaskConfig.from_overrides({"randomize_mass": 1})
    with pytest.raises(ValueError, match=r"expects \[lo, hi\]"):
        TaskConfig.from_overrides({"mass_range": [0.5]})
    with pytest.raises(ValueError, match="obs_space"):
        TaskConfig.from_overrides({"obs_space": "pixels"})
    with pytest.raises(ValueError, match="multiple of the model timestep"):
        TaskConfig.from_overrides({"control_dt": 0.051})
    with pytest.raises(AttributeError, match="read-only"):
        c.success_tolerance = 0.2  # type: ignore[misc]
    assert c.replace(success_tolerance=0.2).success_tolerance == 0.2 and c.success_tolerance == 0.4


def _axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def test_rotation_error_is_double_cover_safe():
    q = _axis_angle([1, 2, 3], 0.7)
    assert quat.angle_between(q, q) == pytest.approx(0.0, abs=1e-7)
    assert quat.angle_between(q, -q) == pytest.approx(0.0, abs=1e-7)
    assert quat.angle_between(_axis_angle([0, 0, 1], math.pi / 2), np.array([1.0, 0, 0, 0])) == pytest.approx(math.pi / 2)
    # a 350 degree rotation is 10 degrees away
    assert quat.angle_between(_axis_angle([0, 1, 0], math.radians(350)), np.array([1.0, 0, 0, 0])) == pytest.approx(math.radians(10))
    # non-unit inputs and batches
    qs = np.stack([2 * q, _axis_angle([1, 0, 0], 0.3)])
    np.testing.assert_allclose(quat.angle_between(qs, np.stack([q, _axis_angle([1, 0, 0], 0.0)])), [0.0, 0.3], atol=1e-7)
    r = quat.uniform(np.random.default_rng(0), 1000)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 1.0)
    assert np.all(r[:, 0] >= 0)


def test_reward_terms_on_hand_built_states():
    c = TaskConfig()
    pos = np.array([0.02, 0.005, 0.3])
    rot = np.array([0.5, 0.05, 0.05])
    dropped = T.is_dropped(c, np.array([[1, 0.87, 0.17], [1, 0.87, 0.17], [1, 0.87, 0.17]]), pos, palm_z=0.151)
    np.testing.assert_array_equal(dropped, [False, False, True])  # 0.3 m away
    reached = T.is_success(c, pos, rot, dropped)
    np.testing.assert_array_equal(reached, [False, True, False])
    a = np.full((3, 20), 0.5)
    prev = rot + 0.1
    terms = T.reward_terms(c, pos, rot, pos, prev, a, reached, dropped, np.array([True, False, False]))
    assert set(terms) == {"distance", "rotation", "action", "success", "fall", "timeout"}
    np.testing.assert_allclose(terms["distance"], -10 * pos, rtol=1e-6)
    lin = T.reward_terms(c.replace(rot_reward_form="linear"), pos, rot, pos, prev, a, reached, dropped, ~reached)
    np.testing.assert_allclose(lin["rotation"], -rot, rtol=1e-6)
    np.testing.assert_allclose(terms["action"], -0.0002 * 20 * 0.25, rtol=1e-6)
    np.testing.assert_allclose(terms["success"], [0, 250, 0])
    np.testing.assert_allclose(terms["fall"], [0, 0, -50])
    np.testing.assert_allclose(terms["timeout"], [-25, 0, 0])
    total = T.total_reward(terms)
    np.testing.assert_allclose(total, sum(terms.values()), rtol=1e-6)
    inv = T.reward_terms(c.replace(rot_reward_form="inverse"), pos, rot, pos, prev, a, reached, dropped, ~reached)
    np.testing.assert_allclose(inv["rotation"], 1.0 / (rot + 0.1), rtol=1e-6)
    prog = T.reward_terms(c.replace(rot_reward_form="progress", rot_reward_scale=50.0), pos, rot, pos, prev, a, reached, dropped, ~reached)
    np.testing.assert_allclose(prog["rotation"], 50.0 * 0.1, rtol=1e-5)
    np.testing.assert_allclose(prog["distance"], -10 * pos, rtol=1e-6)  # the distance stays linear
    both = T.reward_terms(c.replace(rot_reward_form="progress", dist_reward_form="progress"), pos, rot, pos + 0.01, prev, a, reached, dropped, ~reached)
    np.testing.assert_allclose(both["distance"], 10 * 0.01, rtol=1e-4)  # 1 cm closer: +α·0.01


def test_success_is_the_rotation_alone_unless_a_position_tolerance_is_set():
    c = TaskConfig()
    far = np.array([0.05])  # 5 cm from the target position
    assert T.is_success(c, far, np.array([0.05]), np.array([False]))[0]
    assert not T.is_success(c.replace(position_tolerance=0.01), far, np.array([0.05]), np.array([False]))[0]
    assert not T.is_success(c, far, np.array([0.15]), np.array([False]))[0]


def test_near_targets_are_at_the_drawn_angle():
    rng = np.random.default_rng(0)
    q = quat.uniform(rng, 1)[0]
    angles = [float(quat.angle_between(quat.near(rng, q, (0.4, 0.8)), q)) for _ in range(200)]
    assert min(angles) >= 0.4 - 1e-9 and max(angles) <= 0.8 + 1e-9


def test_drop_when_too_low_and_no_success_while_dropped():
    c = TaskConfig()
    low = T.is_dropped(c, np.array([[1.0, 0.87, 0.09]]), np.array([0.0]), palm_z=0.151)
    assert low[0]
    assert not T.is_success(c, np.array([0.0]), np.array([0.0]), low)[0]


@pytest.mark.parametrize("slots,dim", [(0, 52), (5, 82), (8, 100), (19, 166)])
def test_observation_sizes(slots, dim):
    assert T.obs_dim("study", slots) == dim
    assert T.obs_dim("study_joints", slots) == dim + 48
    assert T.obs_dim("openai", slots) == dim - 10
    assert T.obs_dim("blind", slots) == dim - 14
    assert not {"object_pos", "object_quat", "relative_quat", "object_minus_target"} & {n for n, _ in T.base_layout("blind")}
    names = [n for n, _ in T.obs_layout("study", slots)]
    assert names[:7] == ["fingertip_pos", "object_pos", "object_quat", "target_pos", "object_minus_target", "relative_quat", "last_action"]
