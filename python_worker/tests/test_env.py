"""The batched environment: layout, auto-reset, drops, timeouts, consecutive successes,
determinism, bit-identical resume, randomisation, the Gymnasium faces and name errors."""

from __future__ import annotations

import pickle

import gymnasium
import mujoco
import numpy as np
import pytest

from tactile.shared import core
from tactile.sim import constants as C
from tactile.sim.factory import make_batch_env, physics_loader
from tactile.sim.gym_wrappers import ENV_ID, TactileVectorEnv
from tactile.sim.scene import scene_hash
from tactile.sim.sensors import TouchReader

QUIET = {
    "randomize_mass": False,
    "randomize_com": False,
    "randomize_friction": False,
    "randomize_damping": False,
    "action_noise": False,
    "gravity_noise": False,
    "random_forces": False,
    "obs_noise": False,
    "hand_pose_noise": 0.0,
    "object_pos_noise": 0.0,
    "random_object_rotation": False,
    "tactile_noise_force": 0.0,
    "tactile_noise_torque": 0.0,
}
TENNIS = {"name": "tennis"}


def _zeros(env):
    return np.zeros((env.num_envs, env.action_dim))


@pytest.mark.parametrize(
    "regions,slots,dim",
    [([], 0, 52), (["fingertips"], 5, 82), (["fingertips", "THprox", "THpalm", "MFpalm"], 8, 100), (["all"], 19, 166)],
)
def test_observation_layout_and_tactile_slots(regions, slots, dim):
    env = make_batch_env(TENNIS, regions, slots, 1, 0, QUIET)
    assert env.obs_dim == dim and env.reset().shape == (1, dim)
    if slots in (8, 19):
        for _ in range(20):  # ball lands on the palm
            r = env.step(_zeros(env))
        active = core.resolve_regions(regions)
        idx = [core.region_names().index(n) for n in active]
        tac = r.obs[:, 52:].reshape(1, slots, 6)
        fs, ts = env.cfg.tactile_force_scale, env.cfg.tactile_torque_scale
        expected = env.wrench[:, idx] * np.array([fs, fs, fs, ts, ts, ts])
        np.testing.assert_allclose(tac[:, : len(idx)], np.clip(expected, -10, 10), rtol=1e-5, atol=1e-6)
        assert not np.any(tac[:, len(idx) :])
        assert np.abs(env.wrench[0]).sum() > 0, "the resting ball should be felt"
        f = env.frame(0)
        np.testing.assert_array_equal(f["active"], np.isin(core.region_names(), active))


def test_blind_observation_holds_no_object_pose():
    """``obs_space = "blind"``: the study's fingertips, target position and last action, and nothing
    that moves with the object: moving the ball leaves the observation as it is."""
    study = make_batch_env(TENNIS, ["fingertips"], 5, 1, 0, QUIET)
    blind = make_batch_env(TENNIS, ["fingertips"], 5, 1, 0, {**QUIET, "obs_space": "blind"})
    s, b = study.reset(), blind.reset()
    assert blind.obs_dim == 38 + 30 and b.shape == (1, 68)
    np.testing.assert_array_equal(b[:, :15], s[:, :15])  # fingertips
    np.testing.assert_array_equal(b[:, 15:18], s[:, 22:25])  # target position
    np.testing.assert_array_equal(b[:, 18:38], s[:, 32:52])  # last action
    q = blind.obj_qadr
    before = blind._observe(slice(None)).copy()
    blind.physics.qpos[0, q : q + 3] += 0.01
    blind.physics.qpos[0, q + 3 : q + 7] = [0.0, 1.0, 0.0, 0.0]
    np.testing.assert_array_equal(blind._observe(slice(None))[:, :38], before[:, :38])


def test_reset_pose_is_open_and_object_above_palm():
    env = make_batch_env(TENNIS, [], 0, 3, 1, {})
    for i in range(3):
        f = env.frame(i)
        assert f["object_pos"][2] > env.palm_z + 0.035
        bound = 0.2 * np.abs(env.hand_range).max(axis=1)  # the open pose + 0.2 * U(lower, upper)
        act = env.act_joint
        off = f["qpos"] - env.rest_pose
        assert np.all(np.abs(off[act]) <= bound[act] + 1e-12) and np.any(off[act] != 0)
        mcp = [env.joint_names.index(j) for j in C.MCP_FLEX_JOINTS]
        assert np.all(env.rest_pose[mcp] == 0.3) and np.count_nonzero(env.rest_pose) == 4  # slightly cupped
        np.testing.assert_allclose(f["ctrl"], f["qpos"][act])  # targets start at the pose
        assert f["time"] == 0.0 and f["step"] == 0
    # per-env randomisation: each env has its own model
    masses = [env.world(i)[0].body_mass[env.obj_body] for i in range(3)]
    assert len(set(masses)) == 3 and all(0.5 * 0.058 <= x <= 1.5 * 0.058 for x in masses)
    d, p = env.physics.datas[0], env.params[0]
    R = d.xmat[env.obj_body].reshape(3, 3)
    np.testing.assert_allclose(d.xipos[env.obj_body] - d.xpos[env.obj_body], R @ p.com, atol=1e-12)
    assert np.linalg.norm(p.com) > 0


def test_object_friction_wins_over_the_hand():
    env = make_batch_env({"name": "tennis", "friction": 0.3}, [], 0, 1, 0, QUIET)
    for _ in range(10):
        env.step(_zeros(env))
    d = env.physics.datas[0]
    assert d.ncon > 0
    assert d.contact.friction[: d.ncon, 0] == pytest.approx(0.3)


def test_frame_keys_and_shapes():
    env = make_batch_env(TENNIS, ["fingertips"], 5, 2, 0, {})
    env.step(_zeros(env))
    f = env.frame(1)
    assert set(f) == {
        "time", "step", "joint_names", "qpos", "ctrl", "object_pos", "object_quat", "target_pos",
        "target_quat", "region_names", "active", "region_wrench", "region_pos", "region_quat",
        "body_names", "body_pos", "body_quat", "object_shape", "object_size", "region_sensed", "tactile_encoding",
    }  # fmt: skip
    assert f["region_sensed"].shape == (19, 6) and f["tactile_encoding"] == "wrench6"
    assert len(f["joint_names"]) == 24 and f["qpos"].shape == (24,) and f["ctrl"].shape == (20,)
    assert f["region_wrench"].shape == (19, 6) and f["region_pos"].shape == (19, 3) and f["region_quat"].shape == (19, 4)
    assert f["body_pos"].shape == (len(f["body_names"]), 3) and f["body_quat"].shape == (len(f["body_names"]), 4)
    assert f["time"] == pytest.approx(0.05) and f["step"] == 1
    assert f["object_shape"] == "sphere" and f["region_names"] == core.region_names()
    np.testing.assert_allclose(np.linalg.norm(f["region_quat"], axis=1), 1.0)


def test_drop_terminates_penalises_and_auto_resets():
    env = make_batch_env(TENNIS, ["all"], 19, 2, 0, QUIET)
    q = env.obj_qadr
    env.physics.datas[0].qpos[q + 2] = env.palm_z - 0.1  # under the palm: a drop
    r = env.step(_zeros(env))
    np.testing.assert_array_equal(r.dropped, [True, False])
    np.testing.assert_array_equal(r.terminated, [True, False])
    assert not r.truncated.any()
    assert r.reward_terms["fall"][0] == -50.0 and r.reward_terms["fall"][1] == 0.0
    assert r.reward[0] == pytest.approx(sum(float(v[0]) for v in r.reward_terms.values()))
    # same-step auto-reset: env 0 starts a new episode, its last observation is in extras
    assert env.episode_steps[0] == 0 and env.episode_steps[1] == 1
    z_col = 15 + 2
    assert r.extras["final_obs"][0, z_col] < -0.05 < r.obs[0, z_col]
    assert env.frame(0)["object_pos"][2] > env.palm_z


def test_goal_timeout_truncates():
    env = make_batch_env(TENNIS, [], 0, 2, 0, {**QUIET, "goal_timeout_s": 0.15})
    assert env.goal_timeout_steps == 3
    for k in range(3):
        r = env.step(_zeros(env))
        assert not r.terminated.any()
        assert r.truncated.all() == (k == 2)
    np.testing.assert_allclose(r.reward_terms["timeout"], -25.0)
    assert (env.episode_steps == 0).all()


def test_consecutive_successes_count_across_goals():
    over = {**QUIET, "success_tolerance": 3.14, "max_consecutive_successes": 3}
    env = make_batch_env(TENNIS, [], 0, 1, 0, over)
    q = env.obj_qadr
    for k in range(1, 4):
        here = env.physics.datas[0].qpos[q + 3 : q + 7].copy()
        env.goal_quat[0] = here  # a goal orientation the object is already at
        r = env.step(_zeros(env))
        assert r.goal_reached[0] and r.successes[0] == k
        assert r.reward_terms["success"][0] == 250.0
        if k < 3:
            assert not r.terminated[0]
            assert not np.allclose(env.goal_quat[0], here)  # a new goal was drawn
            assert env.goal_steps[0] == 0
    assert r.terminated[0] and not r.truncated[0]
    assert env.successes[0] == 0  # reset after the episode ended


def _rollout(env, actions):
    out = []
    for a in actions:
        r = env.step(a)
        out.append((r.obs.copy(), r.reward.copy(), r.terminated.copy(), r.truncated.copy(), r.successes.copy()))
    return out


def _same(a, b):
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u, v)


def test_same_seed_same_trajectory():
    acts = np.random.default_rng(5).uniform(-1, 1, (12, 2, 20))
    a = _rollout(make_batch_env(TENNIS, ["fingertips"], 5, 2, 7, {"goal_timeout_s": 0.3}), acts)
    b = _rollout(make_batch_env(TENNIS, ["fingertips"], 5, 2, 7, {"goal_timeout_s": 0.3}), acts)
    _same(a, b)
    c = _rollout(make_batch_env(TENNIS, ["fingertips"], 5, 2, 8, {"goal_timeout_s": 0.3}), acts)
    assert not np.array_equal(a[-1][0], c[-1][0])


def test_get_state_set_state_continue_bit_identically():
    over = {"goal_timeout_s": 0.3}  # resets happen inside the continued window
    acts = np.random.default_rng(3).uniform(-1, 1, (20, 2, 20))
    env = make_batch_env(TENNIS, ["all"], 19, 2, 11, over)
    _rollout(env, acts[:8])
    state = pickle.loads(pickle.dumps(env.get_state()))
    ref = _rollout(env, acts[8:])
    ref_frame = env.frame(1)
    other = make_batch_env(TENNIS, ["all"], 19, 2, 999, over)
    other.set_state(state)
    got = _rollout(other, acts[8:])
    _same(ref, got)
    assert any(x[3].any() for x in ref), "the window should include an auto-reset"
    f = other.frame(1)
    for k in ("qpos", "object_pos", "region_wrench", "target_quat", "body_pos"):
        np.testing.assert_array_equal(f[k], ref_frame[k])


def test_gymnasium_env_is_registered_and_passes_check_env():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(ENV_ID, object="golf", regions="fingertips")
    assert env.observation_space.shape == (82,)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    obs2, reward, term, trunc, info = env.step(env.action_space.sample())
    assert obs2.shape == (82,) and isinstance(reward, float) and "reward_terms" in info
    env.close()


def test_vector_env_adapter():
    venv = TactileVectorEnv(object="tennis", regions="thumb", num_envs=2, seed=0, task_overrides=QUIET)
    obs, _ = venv.reset(seed=1)
    assert obs.shape == (2, 52 + 18) and venv.single_observation_space.shape == (70,)
    venv.batch.physics.datas[1].qpos[venv.batch.obj_qadr + 2] = 0.0
    obs, rew, term, trunc, infos = venv.step(np.zeros((2, 20), np.float32))
    assert rew.shape == (2,) and term.tolist() == [False, True]
    assert infos["_final_obs"].tolist() == [False, True] and infos["final_obs"].shape == (2, 70)


def test_unknown_names_and_bad_arguments():
    with pytest.raises(ValueError, match="tenis"):
        make_batch_env({"name": "tenis"}, [], 0, 1, 0, {})
    with pytest.raises(ValueError, match="FFdis"):
        make_batch_env(TENNIS, ["FFdsi"], 5, 1, 0, {})
    with pytest.raises(ValueError, match="did you mean"):
        make_batch_env(TENNIS, [], 0, 1, 0, {"fall_distanse": 0.3})
    with pytest.raises(ValueError, match="fewer than"):
        make_batch_env(TENNIS, ["fingertips"], 4, 1, 0, {})
    env = make_batch_env(TENNIS, [], 0, 2, 0, {})
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((1, 20)))


def test_a_choice_the_code_does_not_handle_raises_naming_it_and_the_allowed_ones():
    """The core checks every setting; where a value still reaches the env that it has no branch
    for (a core that grew a choice the worker lacks), it is an error, not the last branch's
    behaviour."""
    env = make_batch_env(TENNIS, [], 0, 1, 0, QUIET)
    cfg = env.cfg
    object.__setattr__(cfg, "_values", {**cfg.as_dict(), "goal_rotation": "spiral"})
    with pytest.raises(ValueError, match="task.goal_rotation = 'spiral' is not one of uniform, near, axis"):
        env.reset(0)
    with pytest.raises(ValueError, match="task.touch = 'palm' is not one of skin, object, object_native"):
        TouchReader(env.layout, "palm")
    with pytest.raises(ValueError, match="task.physics = 'bullet' is not one of mujoco, warp"):
        physics_loader("bullet")


def test_scene_xml_loads():
    env = make_batch_env({"name": "cube"}, [], 0, 1, 0, {})
    xml = env.scene_xml()
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.nsensordata == env.model.nsensordata and len(scene_hash(xml)) == 64
    assert m.geom(C.OBJECT_GEOM).type[0] == mujoco.mjtGeom.mjGEOM_BOX


def test_sensing_options_in_the_env():
    base = {**QUIET, "obs_space": "study_joints"}
    plain = make_batch_env(TENNIS, ["all"], 19, 1, 0, base)
    avg = make_batch_env(TENNIS, ["all"], 19, 1, 0, {**base, "tactile_average": True})
    pyo = make_batch_env(TENNIS, ["all"], 19, 1, 0, {**base, "touch": "object"})
    obj = make_batch_env(TENNIS, ["all"], 19, 1, 0, {**base, "touch": "object_native", "hand_mcp_flex": 0.0})
    noisy = make_batch_env(TENNIS, ["all"], 19, 1, 0, {**base, "tactile_noise_force": 0.05})
    for _ in range(16):  # the ball lands and rests on the palm
        rs = [e.step(np.zeros((1, 20))) for e in (plain, avg, pyo, obj, noisy)]
    weight = 0.058 * 9.81
    for e in (plain, avg, pyo):
        fz = (e.physics.site_xmat[0][e.layout.site_ids].reshape(19, 3, 3) @ e.wrench[0, :, :3, None])[:, 2, 0].sum()
        assert fz == pytest.approx(-weight, rel=0.05)
    np.testing.assert_allclose(pyo.wrench, plain.wrench, atol=1e-12)  # no self-contacts in the open hand
    # the native object sensors agree on the flat hand, where no two boxes hold the same contact
    fz = (obj.physics.site_xmat[0][obj.layout.site_ids].reshape(19, 3, 3) @ obj.wrench[0, :, :3, None])[:, 2, 0].sum()
    assert fz == pytest.approx(-weight, rel=0.05)
    assert not np.array_equal(avg.wrench, plain.wrench)  # averaged over 25 substeps
    # study_joints: 52 base + 24 joint angles + 24 scaled velocities, then the tactile slots
    assert plain.obs_dim == 100 + 19 * 6
    np.testing.assert_allclose(rs[0].obs[0, 52:76], plain.physics.datas[0].qpos[plain.hand_qadr], atol=1e-6)
    # tactile noise changes the observation, not the recorded wrench
    np.testing.assert_array_equal(noisy.wrench, plain.wrench)
    assert not np.array_equal(rs[4].obs[0, 100:], rs[0].obs[0, 100:])


def test_position_points_fingertips_sites_or_a_row_of_regions():
    body = make_batch_env(TENNIS, [], 0, 1, 0, QUIET)
    site = make_batch_env(TENNIS, [], 0, 1, 0, {**QUIET, "position_points": "tip_sites"})
    middle = make_batch_env(TENNIS, [], 0, 1, 0, {**QUIET, "position_points": "middle"})
    om = middle.reset(0)
    dm = middle.physics.datas[0]
    for k, name in enumerate(["FFmid", "MFmid", "RFmid", "LFmid", "THprox"]):
        sid = middle.model.site(core.region(name).site_name).id
        np.testing.assert_allclose(om[0, 3 * k : 3 * k + 3], dm.site_xpos[sid] - middle.obs_origin, atol=1e-6)
    np.testing.assert_allclose(middle.privileged_state(), body.privileged_state(), atol=1e-6)  # the critic sees the fingertips
    ob, os_ = body.reset(0), site.reset(0)
    d = body.physics.datas[0]
    np.testing.assert_allclose(ob[0, :3], d.xpos[body.fingertip_ids[0]] - body.obs_origin, atol=1e-6)
    gap = np.linalg.norm((os_[0, :15] - ob[0, :15]).reshape(5, 3), axis=1)
    assert np.all((gap > 0.02) & (gap < 0.03))  # the S_*tip sites sit about 2.6 cm beyond the body origins


def test_a_held_object_at_the_goal_orientation_is_a_success():
    """Success is the rotation (IsaacGymEnvs): an object resting on the hand at the target
    orientation counts, wherever the target position is."""
    env = make_batch_env(TENNIS, [], 0, 1, 0, QUIET)
    for _ in range(20):  # the ball lands and rests on the palm
        r = env.step(_zeros(env))
    assert not r.dropped[0]
    q = env.obj_qadr
    env.goal_quat[0] = env.physics.datas[0].qpos[q + 3 : q + 7]
    env.goal_pos[0] = env.physics.datas[0].qpos[q : q + 3] + [0.0, 0.0, 0.03]  # 3 cm above where it rests
    r = env.step(_zeros(env))
    assert r.goal_reached[0] and r.successes[0] == 1 and r.pos_error[0] > 0.02
    strict = make_batch_env(TENNIS, [], 0, 1, 0, {**QUIET, "position_tolerance": 0.01})
    for _ in range(20):
        strict.step(_zeros(strict))
    strict.goal_quat[0] = strict.physics.datas[0].qpos[q + 3 : q + 7]
    strict.goal_pos[0] = strict.physics.datas[0].qpos[q : q + 3] + [0.0, 0.0, 0.03]
    assert not strict.step(_zeros(strict)).goal_reached[0]


@pytest.mark.parametrize("name", ["tennis", "golf", "softball", "ellipsoid", "cube"])
def test_targets_are_drawn_where_the_hand_holds_the_object(name):
    """Drawn target positions lie near places where the object was seen at rest on the hand; the
    Gymnasium-Robotics box the task used before lies mostly out of reach (the control)."""
    from tactile.sim.holdregion import measure

    rest = measure(name, drops=48, settle_s=3.0, seed=1)
    assert rest.drops <= 0.1 * rest.total, f"{rest.drops} of {rest.total} {name} drops rolled off the open hand"
    env = make_batch_env({"name": name}, [], 0, 1, 0, QUIET)
    rng = np.random.default_rng(0)
    goals = rng.uniform(env._goal_lo, env._goal_hi, (2000, 3))
    gr = rng.uniform([-0.04, -0.06, 0.0], [0.04, 0.02, 0.06], (2000, 3))
    near, old = rest.distance_to_rest(goals), rest.distance_to_rest(gr)
    print(f"{name}: drawn targets within 1 cm of a resting position {np.mean(near < 0.01):.0%} (median {np.median(near) * 100:.1f} cm); "
          f"the old box {np.mean(old < 0.01):.0%} (median {np.median(old) * 100:.1f} cm)")
    assert np.median(near) < 0.012 and np.mean(near < 0.015) > 0.65
    assert np.median(old) > 0.03


def test_worlds_share_one_model_with_their_own_parameters():
    """A world's arrays written into the shared model give exactly the model a world of its own
    would have after the same episode (every numeric field compared), so sharing changes no physics."""
    import copy

    from tactile.sim.randomize import ModelRandomizer
    from tactile.sim.scene import build_scene, shape_inertia

    env = make_batch_env(TENNIS, ["all"], 19, 3, 5, {})
    for _ in range(3):
        env.step(np.random.default_rng(0).uniform(-1, 1, (3, 20)))
    pristine, _ = build_scene(env.obj)
    differ = 0
    for i in (2, 0, 1):
        ref = copy.deepcopy(pristine)
        ModelRandomizer(ref, shape_inertia(env.obj), np.asarray(env.obj.com_offset)).apply(ref, mujoco.MjData(ref), env.params[i])
        shared, _ = env.world(i)
        fields = [f for f in dir(ref) if not f.startswith("_") and isinstance(getattr(ref, f), np.ndarray)]
        assert len(fields) > 100
        for f in fields:
            np.testing.assert_array_equal(getattr(shared, f), getattr(ref, f), err_msg=f)
        np.testing.assert_array_equal(shared.opt.gravity, ref.opt.gravity)
        differ += int(not np.array_equal(ref.body_mass, pristine.body_mass))
    assert differ == 3, "each world has its own randomised mass"
