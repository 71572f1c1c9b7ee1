"""The MuJoCo Warp backend (``task.physics = "warp"``) against MuJoCo's C engine, on Warp's CPU device.

The same kernels run on a GPU; these tests check the model, one physics step from recorded states,
the resting forces, and the environment's observations, rewards, resume and overflow report. The
first test in a process compiles MuJoCo Warp's kernels (about 40-100 s on a cold cache, kept under
the user's Warp cache folder for the next run).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
import pytest
import torch

from tactile.shared import core
from tactile.shared.xp import to_host
from tactile.sim import constants as C
from tactile.sim.env import TactileBatchEnv
from tactile.sim.factory import make_batch_env
from tactile.sim.physics_warp import PhysicsOverflow, WarpPhysics, step_one_world
from tactile.sim.scene import ObjectSpec, build_scene, scene_hash
from tactile.sim.sensors import RegionLayout, read_regions, world_force
from tactile.sim.warp_check import one_step, recorded_states

wp = pytest.importorskip("warp")
mjw = pytest.importorskip("mujoco_warp")
wp.config.log_level = wp.LOG_WARNING

TOL = 5e-4
"""MuJoCo Warp's own tolerance against the C engine (float32 against float64)."""
DEVICE = os.environ.get("TACTILE_WARP_DEVICE", "cpu")
"""The Warp device the tests run on: Warp's CPU device by default, ``cuda`` on a GPU machine."""
WARP = {"physics": "warp", "device": DEVICE}
QUIET = {"obs_noise": False, "action_noise": False, "random_forces": False, "tactile_noise_force": 0.0, "tactile_noise_torque": 0.0}
"""No per-step noise: the device draws it from its own generator, so only a quiet task compares value for value."""


@pytest.mark.parametrize("object_sensors", [False, True], ids=["skin", "object_native"])
def test_the_scene_goes_on_the_device_for_every_object_and_sensing_mode(object_sensors: bool) -> None:
    for name in core.object_names():
        model, xml = build_scene(ObjectSpec.from_catalog(name), object_sensors=object_sensors)
        wm = mjw.put_model(model)
        assert wm.nsensordata == model.nsensordata, name
        assert model.geom(C.ZERO_MARGIN_GEOMS[0]).margin[0] == 0.0
        # one compiled scene for both backends: the XML round-trips to the same model and hash
        again = mujoco.MjModel.from_xml_string(xml)
        assert again.nsensordata == model.nsensordata and scene_hash(xml) == scene_hash(build_scene(ObjectSpec.from_catalog(name), object_sensors)[1])


@pytest.fixture(scope="module")
def states() -> dict[str, tuple[mujoco.MjModel, mujoco.MjData]]:
    return recorded_states()


@pytest.mark.parametrize("which", ["rest", "grasp", "finger_on_finger"])
def test_one_step_matches_the_c_engine(states: dict[str, tuple[mujoco.MjModel, mujoco.MjData]], which: str) -> None:
    m, d0 = states[which]
    r = one_step(m, d0, DEVICE)
    if which == "finger_on_finger":
        assert r["hand_hand_contacts"] > 0, "the curled hand should touch itself"
    assert r["contacts_c"] > 0 and r["overflow"] == []
    assert r["contacts_warp"] == r["contacts_c"], r
    # float32 against float64, relative to the state's largest region force (N; 1 N at least): with
    # positions about 1 m from the origin float32 resolves 6e-8 m of a penetration of about 1e-4 m,
    # so a grasp's forces carry about 5e-4 of relative error (docs/gpu.md)
    assert r["sensordata_abs"] < TOL * max(1.0, r["force_scale"]), r
    # qacc in the inertia metric (M·qacc, N and N·m): the solver's float32 tolerance (1e-6) leaves
    # up to about 1e-2 rad/s² on the ball's rotation (inertia 4.7e-5 kg·m²), 5e-7 N·m of torque
    assert r["qfrc_abs"] < TOL * r["qfrc_scale"], r
    assert r["qacc_abs"] < 0.05, r
    assert r["qpos_abs"] < 1e-6, r


def test_region_forces_carry_the_ball_at_rest_on_the_device(states: dict[str, tuple[mujoco.MjModel, mujoco.MjData]]) -> None:
    m, d0 = states["rest"]
    wd = step_one_world(m, d0, 50, DEVICE)
    h = mujoco.MjData(m)
    h.sensordata[:] = wd.sensordata.numpy()[0]
    h.site_xpos[:] = wd.site_xpos.numpy()[0]
    h.site_xmat[:] = wd.site_xmat.numpy()[0].reshape(-1, 9)
    L = RegionLayout.from_model(m)
    total = world_force(read_regions(m, h, L, "skin"), h.site_xmat[L.site_ids]).sum(axis=0)
    weight = float(m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, C.OBJECT_BODY)] * 9.81)
    assert total[2] == pytest.approx(-weight, rel=0.01), total
    assert np.hypot(total[0], total[1]) < 0.01 * weight


@pytest.fixture(scope="module")
def pair() -> tuple[TactileBatchEnv, TactileBatchEnv]:
    w = make_batch_env({"name": "tennis"}, ["all"], 19, 2, 0, {**WARP, **QUIET})
    c = make_batch_env({"name": "tennis"}, ["all"], 19, 2, 0, QUIET)
    assert isinstance(w.physics, WarpPhysics) and not isinstance(c.physics, WarpPhysics)
    return w, c


def test_observations_rewards_and_state_mean_the_same_as_on_the_cpu(pair: tuple[TactileBatchEnv, TactileBatchEnv]) -> None:
    w, c = pair
    assert (w.obs_dim, w.state_dim, w.obs_layout, w.state_layout) == (c.obs_dim, c.state_dim, c.obs_layout, c.state_layout)
    ow, oc = w.reset(3), c.reset(3)
    # the task runs on the device: torch tensors there, float32
    assert isinstance(ow, torch.Tensor) and ow.device.type == DEVICE and ow.dtype == torch.float32
    ow = to_host(ow)
    base = w.base_dim
    # positions, orientations and actions: float32 kinematics of the same state
    np.testing.assert_allclose(ow[:, :base], oc[:, :base], atol=1e-5)
    np.testing.assert_allclose(to_host(w.privileged_state())[:, : base - 20], c.privileged_state()[:, : base - 20], atol=1e-5)
    # touch: forces of the (self-)contacts at the start pose, through a float32 solver
    np.testing.assert_allclose(ow[:, base:], oc[:, base:], atol=5e-3)
    a = np.random.default_rng(1).uniform(-1, 1, (2, C.NUM_ACTIONS)).astype(np.float32)
    rw, rc = w.step(a), c.step(a)
    assert all(isinstance(x, torch.Tensor) for x in (rw.obs, rw.reward, rw.terminated, *rw.reward_terms.values()))
    np.testing.assert_allclose(to_host(rw.obs)[:, :base], rc.obs[:, :base], atol=1e-3)
    np.testing.assert_allclose(to_host(rw.reward), rc.reward, atol=1e-3)
    for k, v in rc.reward_terms.items():
        np.testing.assert_allclose(to_host(rw.reward_terms[k]), v, atol=1e-3, err_msg=k)
    assert (to_host(rw.terminated) == rc.terminated).all() and (to_host(rw.successes) == rc.successes).all()
    f = w.frame(0)
    assert f["region_names"] == c.frame(0)["region_names"] and f["region_wrench"].shape == (core.NUM_REGIONS, 6)


def test_noise_is_drawn_on_the_device_with_the_configured_spread_and_resumes() -> None:
    w = make_batch_env({"name": "tennis"}, ["all"], 19, 64, 0, {**WARP, "tactile_noise_force": 0.5, "obs_noise": True})
    assert w.draws.gen is not None and w.draws.gen.device.type == DEVICE
    # one state observed twice: the difference is the fresh per-step noise of two draws
    a, b = to_host(w._observe(slice(None))), to_host(w._observe(slice(None)))
    force_cols = [w.base_dim + 6 * k + j for k in range(19) for j in range(3)]
    spread = np.std(a[:, force_cols] - b[:, force_cols]) / np.sqrt(2)
    assert spread == pytest.approx(0.5 * w.cfg.tactile_force_scale, rel=0.05)
    ft = np.std(a[:, :15] - b[:, :15]) / np.sqrt(2)
    assert ft == pytest.approx(w.cfg.fingertip_noise_std, rel=0.1)
    # the device generator is part of the state: the same draws after a restore
    saved = w.get_state()
    first = to_host(w._observe(slice(None)))
    w.set_state(saved)
    np.testing.assert_array_equal(to_host(w._observe(slice(None))), first)


def test_resume_continues_exactly_on_the_warp_cpu_device(pair: tuple[TactileBatchEnv, TactileBatchEnv]) -> None:
    w, _ = pair
    w.reset(5)
    a = np.zeros((2, C.NUM_ACTIONS), np.float32)
    for _ in range(3):
        w.step(a)
    saved = w.get_state()
    first = [w.step(a).obs for _ in range(3)]
    w.set_state(saved)
    again = [w.step(a).obs for _ in range(3)]
    for x, y in zip(map(to_host, first), map(to_host, again), strict=True):
        if DEVICE == "cpu":
            np.testing.assert_array_equal(x, y)
        else:  # a GPU sums contact and sensor terms with atomics, in no fixed order
            np.testing.assert_allclose(x, y, atol=1e-3)
    # the checkpoint is in MuJoCo's layout: the C engine takes it as it is
    assert saved["physics"].shape[1] == mujoco.mj_stateSize(w.model, mujoco.mjtState.mjSTATE_INTEGRATION)
    info = w.physics.describe()  # type: ignore[attr-defined]
    assert info["device"].startswith(DEVICE) and info["nworld"] == 2 and "body_mass" in info["batched_fields"]


def test_per_world_parameters_reach_the_device(pair: tuple[TactileBatchEnv, TactileBatchEnv]) -> None:
    w, _ = pair
    w.reset(7)
    w.step(np.zeros((2, C.NUM_ACTIONS), np.float32))
    p = w.physics
    assert isinstance(p, WarpPhysics)
    masses = p.wm.body_mass.numpy()[:, w.obj_body].copy()
    np.testing.assert_allclose(masses, [p.mass for p in w.params], rtol=1e-6)
    assert masses[0] != masses[1]  # randomised per world (task.randomize_mass is on by default)
    np.testing.assert_allclose(p.wm.opt.gravity.numpy(), np.array([p.gravity for p in w.params]), rtol=1e-6)
    # a world that starts a new episode: its row of every batched field, and no other, is copied
    before = {f: getattr(p.wm, f).numpy().copy() for f in p.batched}
    w._reset_many(np.array([1]))
    w._finish_resets(np.array([1]))
    assert not p.dirty
    np.testing.assert_allclose(p.wm.body_mass.numpy()[:, w.obj_body], [p.mass for p in w.params], rtol=1e-6)
    assert p.wm.body_mass.numpy()[1, w.obj_body] != masses[1]
    for f in p.batched:
        np.testing.assert_array_equal(getattr(p.wm, f).numpy()[0], before[f][0], err_msg=f)
        np.testing.assert_allclose(getattr(p.wm, f).numpy()[1], w.worlds.arrays[f][1].reshape(before[f][1].shape), rtol=1e-6, atol=1e-7, err_msg=f)


def test_the_one_field_shared_across_worlds_is_unused_by_this_scene(pair: tuple[TactileBatchEnv, TactileBatchEnv]) -> None:
    """MuJoCo Warp does not batch ``dof_length``, which ``mj_setConst`` changes with a randomised
    centre of mass (the ball's rotational dofs, 0.035 to about 0.04 m). MuJoCo (Warp) reads it only
    to weight velocities for island sleeping: with sleeping off, sharing it changes nothing."""
    w, _ = pair
    assert "dof_length" not in w.physics.batched  # type: ignore[attr-defined]
    assert not w.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP


def test_a_buffer_overflow_is_reported_not_silent() -> None:
    env = make_batch_env({"name": "tennis"}, [], 0, 1, 0, WARP, njmax=4)
    with pytest.raises(PhysicsOverflow, match="NEFC.*raise nconmax .* or njmax \\(now 4\\)"):
        env.step(np.zeros((1, C.NUM_ACTIONS), np.float32))


def test_touch_read_from_the_host_contact_list_is_refused() -> None:
    with pytest.raises(ValueError, match="touch"):
        make_batch_env({"name": "tennis"}, [], 0, 1, 0, {**WARP, "touch": "object"})


def test_env_check_on_warp_prints_the_same_report_as_on_the_cpu(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from tactile.__main__ import main

    reports = {}
    for backend in ("mujoco", "warp"):
        assert main(["env-check", "--json", "--settle-s", "0.6", "--backend", backend, "--device", DEVICE]) == 0
        reports[backend] = json.loads(capsys.readouterr().out)
    cpu, gpu = reports["mujoco"], reports["warp"]
    assert cpu.keys() == gpu.keys() and cpu["regions"].keys() == gpu["regions"].keys()
    assert gpu["engine"]["backend"] == "warp" and gpu["engine"]["device"].startswith(DEVICE)
    assert gpu["total_force_world_N"][2] == pytest.approx(-gpu["weight_N"], rel=0.02)
    for name, r in cpu["regions"].items():
        assert gpu["regions"][name]["magnitude_N"] == pytest.approx(r["magnitude_N"], abs=0.02), name


def test_training_on_the_device_keeps_tensors_there_and_resumes_exactly(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """rl_games on the warp env: observations, rewards and actions stay torch tensors (no host
    copy per step), and a run interrupted in its third epoch resumes to the same metrics."""
    import io
    import json
    import signal

    from tactile.learn.learner import BatchVecEnv
    from tactile.learn.train import run_train
    from tactile.shared.protocol_io import Protocol

    from dummy_env import make_spec, write_spec

    vec = BatchVecEnv(make_batch_env({"name": "tennis"}, ["FFdis", "THdis"], 5, 2, 0, WARP), privileged=True)
    first = vec.reset(0)
    assert isinstance(first["obs"], torch.Tensor) and isinstance(first["states"], torch.Tensor) and vec.on_device
    obs, reward, done, info = vec.step(torch.zeros((2, C.NUM_ACTIONS), device=first["obs"].device))
    assert all(isinstance(x, torch.Tensor) for x in (obs["obs"], reward, done, info["time_outs"]))
    assert reward.dtype == torch.float32 and done.dtype == torch.uint8

    spec = make_spec(epochs=3, num_envs=2, horizon=4, checkpoint_every=1, task={**WARP}, learner={"dense_units": 32, "lstm_units": 16, "num_minibatches": 1, "seq_length": 4})
    full, cut = tmp_path / "full", tmp_path / "cut"
    write_spec(full, spec)
    write_spec(cut, spec)

    def train(run_dir, factory):  # type: ignore[no-untyped-def]
        return run_train(run_dir, Protocol(io.StringIO()), factory)

    assert train(full, make_batch_env) == 0
    steps = [0]

    def interrupting(*args, **kw):  # type: ignore[no-untyped-def]
        env = make_batch_env(*args, **kw)
        if env.num_envs > 1:
            step = env.step

            def counted(actions):  # type: ignore[no-untyped-def]
                steps[0] += 1
                if steps[0] == 2 * 4 + 2:
                    os.kill(os.getpid(), signal.SIGINT)
                return step(actions)

            env.step = counted  # type: ignore[method-assign]
        return env

    assert train(cut, interrupting) != 0
    assert train(cut, make_batch_env) == 0

    def rows(run_dir):  # type: ignore[no-untyped-def]
        timing = ("wall_s", "steps_per_s", "env_time_s", "rollout_time_s", "update_time_s", "epoch_time_s")
        lines = (run_dir / "metrics.jsonl").read_text().splitlines()
        return [{k: v for k, v in json.loads(line).items() if k not in timing} for line in lines]

    if DEVICE == "cpu":
        assert rows(cut) == rows(full)
    else:
        assert [r["epoch"] for r in rows(cut)] == [r["epoch"] for r in rows(full)]

    # evaluation on the warp env: the policy's episode played and recorded from the device's state
    from tactile.learn.evaluate import run_evaluate
    from tactile.shared.runfolder import RunPaths

    before = set(RunPaths(full).episodes.glob("*.mcap"))  # the run's own final evaluation
    assert run_evaluate(full, 1, True, Protocol(io.StringIO()), make_batch_env) == 0
    added = set(RunPaths(full).episodes.glob("*.mcap")) - before
    assert len(added) == 1 and next(iter(added)).stat().st_size > 0
