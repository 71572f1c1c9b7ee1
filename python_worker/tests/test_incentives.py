"""What the reward pays for dropping, holding and doing the task, for every shipped plan, and what
the action noise does to a hand told to hold still (``tactile.sim.incentives``)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from tactile import _core
from tactile.sim import incentives as I
from tactile.sim.factory import make_batch_env
from tactile.sim.task import TaskConfig

ROOT = Path(__file__).resolve().parents[2]
PLANS = sorted((ROOT / "sweeps").rglob("*.toml"))


def _hold_region(name: str) -> list[list[float]]:
    return json.loads(_core.object_spec_json(name))["hold_region"]


def test_every_shipped_plan_is_found() -> None:
    names = {p.relative_to(ROOT / "sweeps").as_posix() for p in PLANS}
    assert {"quickstart.toml", "ladder/1-spin.toml", "ladder/3-study.toml", "study/tennis-5of19.toml"} <= names


@pytest.mark.parametrize("plan", PLANS, ids=lambda p: p.relative_to(ROOT / "sweeps").as_posix())
def test_every_shipped_plan_pays_more_for_holding_than_dropping_and_most_for_the_task(plan: Path) -> None:
    doc = tomllib.loads(plan.read_text())
    for obj in doc.get("object", [{"name": "tennis"}]):
        v = I.plan_values(doc.get("task", {}), doc.get("learner", {}), _hold_region(obj["name"]))
        assert v.ordered(), f"{plan.name}, {obj['name']}: drop {v.drop:.1f}, hold {v.hold:.1f}, turn {v.turn:.1f}"


def test_the_studys_printed_linear_form_makes_dropping_the_best_of_the_three() -> None:
    # The negative control of the test above: the same computation tells a wrong reward.
    v = I.values(TaskConfig(rot_reward_form="linear"), 0.998, True, _hold_region("tennis"))
    assert v.hold < v.drop < 0, v
    assert v.hold < -1000  # a goal held but never reached costs 20x a drop


def test_a_progress_rotation_reward_with_a_linear_distance_prefers_dropping_to_holding() -> None:
    # Why the progress plans make the distance term a progress too.
    cfg = TaskConfig(rot_reward_form="progress", rot_reward_scale=100.0, timeout_penalty=0.0)
    v = I.values(cfg, 0.998, True, _hold_region("tennis"))
    assert v.hold < v.drop
    v2 = I.values(cfg.replace(dist_reward_form="progress"), 0.998, True, _hold_region("tennis"))
    assert v2.hold == pytest.approx(0.0, abs=1e-6) and v2.drop < v2.hold < v2.turn


def test_the_default_reward_is_the_inverse_form_and_keeps_its_order_for_every_object() -> None:
    cfg = TaskConfig()
    assert cfg.rot_reward_form == "inverse" and cfg.dist_reward_form == "linear"
    for obj in json.loads(_core.objects_json()):
        v = I.values(cfg, 0.998, True, obj["hold_region"])
        assert v.ordered(), (obj["name"], v)
    # Without bootstrapped time-outs the hold is one goal's return, still above a drop.
    assert I.values(cfg, 0.998, False, _hold_region("tennis")).ordered()


def test_start_angles_of_the_goal_distributions() -> None:
    rng = np.random.default_rng(0)
    from tactile.shared import quat

    a = quat.angle_between(quat.uniform(rng, 20000), quat.uniform(rng, 20000))
    assert float(np.mean(a)) == pytest.approx(I.UNIFORM_MEAN_ANGLE, abs=0.02)
    assert I.start_angle(TaskConfig(goal_rotation="axis", goal_angle_range=[0.5, 0.7])) == pytest.approx(0.6)


def test_the_value_models_inputs_match_the_env() -> None:
    """The hold's distance and angle are what the env's resting balls and fresh goals give."""
    cfg = TaskConfig()
    env = make_batch_env({"name": "tennis"}, [], 0, 24, 3, cfg)
    zero = np.zeros((env.num_envs, env.action_dim))
    start = np.asarray(env.prev_rot_err, dtype=float).copy()
    pos_err, kept = [], np.ones(env.num_envs, bool)
    for t in range(40):
        out = env.step(zero)
        kept &= ~np.asarray(out.extras["done"]) & ~np.asarray(out.goal_reached)
        if t >= 20:
            pos_err.append(np.asarray(out.pos_error))
    d = np.mean(np.array(pos_err)[:, kept])
    assert 0.5 * I.hold_distance(cfg, _hold_region("tennis")) < d < 2.0 * I.hold_distance(cfg, _hold_region("tennis"))
    assert abs(float(start.mean()) - I.UNIFORM_MEAN_ANGLE) < 0.35


def _held_env(task: dict[str, object]):
    env = make_batch_env({"name": "tennis"}, [], 0, 4, 0, task)
    zero = np.zeros((env.num_envs, env.action_dim))
    for _ in range(20):
        env.step(zero)
    return env, zero


@pytest.mark.parametrize("plan", ["default", "quickstart"])
def test_through_the_env_a_drop_costs_the_fall_penalty_holding_pays_and_reaching_pays_the_bonus(plan: str) -> None:
    task = {} if plan == "default" else tomllib.loads((ROOT / "sweeps/quickstart.toml").read_text())["task"]
    cfg = TaskConfig.from_overrides(task)
    quiet = {**task, "random_forces": False, "action_noise": False}
    # Hold: zero actions on a resting ball.
    env, zero = _held_env(quiet)
    held = [float(np.mean(env.step(zero).reward)) for _ in range(20)]
    if cfg.rot_reward_form == "inverse":
        assert np.mean(held) > 0  # each held step pays
    else:
        assert abs(np.mean(held)) < 0.5  # progress: holding still neither pays nor costs
    # Drop: the ball moved 20 cm under the palm in world 0.
    m, d = env.world(0)
    d.qpos[env.obj_qadr + 2] -= 0.2
    d.qvel[:] = 0
    mujoco.mj_forward(m, d)
    out = env.step(zero)
    assert bool(out.dropped[0]) and bool(out.terminated[0])
    assert float(out.reward_terms["fall"][0]) == -cfg.fall_penalty
    assert float(out.reward[0]) < -cfg.fall_penalty + 5
    # Reach: the ball turned onto its goal in world 1.
    m, d = env.world(1)
    d.qpos[env.obj_qadr + 3 : env.obj_qadr + 7] = np.asarray(env.goal_quat[1])
    d.qvel[:] = 0
    mujoco.mj_forward(m, d)
    out = env.step(zero)
    assert bool(out.goal_reached[1]) and not bool(out.dropped[1])
    assert float(out.reward_terms["success"][1]) == cfg.success_bonus
    assert float(out.reward[1]) > cfg.success_bonus


def test_zero_actions_on_the_study_task_keep_the_ball_and_the_fingertips() -> None:
    r = I.zero_action_drift("tennis", {}, num_envs=128, steps=150, seed=0)
    assert r["dropped_share"] <= 0.05, r
    assert r["target_drift_rms_rad"] == 0.0, r  # the noise never reaches the commanded targets
    assert r["targets_at_limit_share"] == 0.0, r
    assert r["fingertip_moved_mean_mm"] < 6.0, r


def test_integrated_action_noise_walks_the_targets_away() -> None:
    # The negative control of the test above: IGE's noise integrated under relative control.
    r = I.zero_action_drift("tennis", {"action_noise_mode": "integrated"}, num_envs=16, steps=150, seed=0)
    assert r["target_drift_rms_rad"] > 0.3, r
    assert r["fingertip_moved_mean_mm"] > 30.0, r


def test_target_noise_reaches_the_actuators_and_not_the_commanded_targets() -> None:
    env = make_batch_env({"name": "tennis"}, [], 0, 2, 0, {"action_noise_std": 0.3})
    before = np.asarray(env.targets).copy()
    env.step(np.zeros((2, env.action_dim)))
    np.testing.assert_array_equal(np.asarray(env.targets), before)
    applied = np.asarray(env.ctrl_targets)
    assert np.abs(applied - before).max() > 0.01
    assert np.abs(applied - before).max() <= TaskConfig().action_scale * 2.0  # one step's noise, not a walk
    _, d = env.world(0)
    np.testing.assert_array_equal(d.ctrl, applied[0])
