"""Region sensing: each region sees its own contacts only, forces balance the object's weight,
the native sensors agree with the Python reference, and the object-only modes drop self-contacts."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tactile.shared import core
from tactile.shared.xp import Draws
from tactile.sim import constants as C
from tactile.sim.envcheck import drop_and_settle
from tactile.sim.factory import make_batch_env
from tactile.sim.scene import build_scene
from tactile.sim.sensors import RegionLayout, add_noise, python_region_wrench, read_regions, to_site_frame, world_force

PROBE_R = 0.003


@pytest.fixture(scope="module")
def probe_scene():
    m, _ = build_scene({"name": "probe", "shape": "sphere", "size": [PROBE_R, 0, 0], "mass": 0.005})
    return m, mujoco.MjData(m), RegionLayout.from_model(m)


@pytest.fixture(scope="module")
def hand_scene():
    m, _ = build_scene({"name": "tennis"}, object_sensors=True)
    return m, mujoco.MjData(m), RegionLayout.from_model(m)


def _object_qadr(m):
    return m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, C.OBJECT_JOINT)]


def test_no_contact_reads_zero(hand_scene):
    m, d, L = hand_scene
    mujoco.mj_resetData(m, d)
    d.qpos[_object_qadr(m) + 2] = 1.0  # far above the hand
    mujoco.mj_forward(m, d)
    assert d.ncon == 0
    for mode in ("skin", "object_native", "object"):
        assert not np.any(read_regions(m, d, L, mode))
    assert not np.any(d.sensordata[L.sensor_rows])


@pytest.mark.parametrize("k", range(core.NUM_REGIONS), ids=core.region_names())
def test_probe_on_each_region_is_seen_by_that_region_only(probe_scene, k):
    m, d, L = probe_scene
    region = core.regions()[k]
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    sid, gid = L.site_ids[k], L.geom_ids[k]
    # palmar outward normal of the region in its body frame (see regions.toml)
    n_body = np.array([-1.0, 0, 0]) if region.name in ("THdis", "THprox") else np.array([0, -1.0, 0])
    n = d.site_xmat[sid].reshape(3, 3) @ n_body
    start = d.site_xpos[sid] + 0.1 * n
    dist = mujoco.mju_rayGeom(d.geom_xpos[gid], d.geom_xmat[gid], m.geom_size[gid], start, -n, m.geom_type[gid])
    assert dist > 0, "the ray from outside the palmar side misses the region's geom"
    surface = start - dist * n
    local = d.site_xmat[sid].reshape(3, 3).T @ (surface - d.site_xpos[sid])
    assert np.all(np.abs(local) < m.site_size[sid]), "the geom's palmar surface lies outside the region box"
    d.qpos[_object_qadr(m) : _object_qadr(m) + 3] = surface + n * (PROBE_R - 0.0005)  # 0.5 mm deep
    mujoco.mj_forward(m, d)
    w = read_regions(m, d, L)
    mags = np.linalg.norm(w[:, :3], axis=1)
    assert mags[k] > 1e-3, f"{region.name} does not see the probe"
    others = [core.region_names()[j] for j in range(core.NUM_REGIONS) if j != k and mags[j] > 0]
    assert others == [], f"probe on {region.name} also seen by {others}"
    # force ON the hand points into the hand (against the outward normal)
    assert w[k, :3] @ n_body < -0.5 * mags[k]
    np.testing.assert_allclose(w, python_region_wrench(m, d, L), atol=1e-12)


def test_tennis_ball_resting_weighs_mg():
    r = drop_and_settle({"name": "tennis"}, settle_s=1.0)
    assert r.data.qpos[_object_qadr(r.model) + 2] > 0.16  # on the hand
    assert abs(-r.total_force[2] - r.weight) < 0.02 * r.weight
    assert np.linalg.norm(r.total_force[:2]) < 0.02 * r.weight
    L = RegionLayout.from_model(r.model)
    np.testing.assert_allclose(r.wrench, python_region_wrench(r.model, r.data, L), atol=1e-12)
    np.testing.assert_allclose(r.wrench, read_regions(r.model, r.data, L, "object"), atol=1e-12)


@pytest.mark.parametrize("name,settle", [("golf", 1.0), ("softball", 0.5), ("ellipsoid", 1.0), ("cube", 1.0)])
def test_other_objects_rest_and_report(name, settle):
    # the softball rolls off a flat hand eventually: read it at 0.5 s while it is still on the palm
    r = drop_and_settle({"name": name}, settle_s=settle)
    assert r.data.qpos[_object_qadr(r.model) + 2] > 0.155
    touched = [n for n, f in zip(core.region_names(), r.wrench) if np.linalg.norm(f[:3]) > 1e-3]
    assert touched, f"{name}: no region reports a force"
    assert abs(-r.total_force[2] - r.weight) < 0.02 * r.weight, (name, r.total_force, r.weight)
    js = r.as_json()
    assert js["weight_N"] == pytest.approx(r.weight)
    assert set(js["regions"]) == set(core.region_names())


def test_self_contact_is_seen_in_geom_mode_but_not_in_object_modes(hand_scene):
    m, d, L = hand_scene
    mujoco.mj_resetData(m, d)
    d.qpos[_object_qadr(m) + 2] = 1.0
    for j, v in {"THJ4": 0.7, "THJ3": 1.0, "THJ0": -0.39, "FFJ2": 0.9, "FFJ1": 0.9, "FFJ0": 1.03}.items():
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "robot0:" + j)]] = v
    mujoco.mj_forward(m, d)
    geom = read_regions(m, d, L, "skin")
    assert np.linalg.norm(geom[core.region_names().index("FFdis"), :3]) > 0.1
    assert not np.any(read_regions(m, d, L, "object_native"))
    assert not np.any(read_regions(m, d, L, "object"))


def test_batched_transform_matches_single_and_world_force():
    rng = np.random.default_rng(0)
    raw = rng.normal(size=(3, 4, 19, 10))
    pos = rng.normal(size=(3, 4, 19, 3))
    q = rng.normal(size=(3, 4, 19, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    mat = np.zeros((3, 4, 19, 9))
    for idx in np.ndindex(3, 4, 19):
        mujoco.mju_quat2Mat(mat[idx], q[idx])
    out = to_site_frame(raw, pos, mat, -1.0)
    R = mat[1, 2, 5].reshape(3, 3)
    f, t, c = raw[1, 2, 5, 1:4], raw[1, 2, 5, 4:7], raw[1, 2, 5, 7:10]
    np.testing.assert_allclose(out[1, 2, 5, :3], -R.T @ f)
    np.testing.assert_allclose(out[1, 2, 5, 3:], -R.T @ (t + np.cross(c - pos[1, 2, 5], f)))
    np.testing.assert_allclose(world_force(out, mat)[1, 2, 5], -f)


def test_noise_is_added_with_the_requested_spread():
    w = np.zeros((2000, 19, 6))
    add_noise(w, Draws(np.random.default_rng(1)), 0.1, 0.0)
    assert np.std(w[..., :3]) == pytest.approx(0.1, rel=0.02)
    assert not np.any(w[..., 3:])


def _args(**kw):
    import argparse

    base = {"object": "tennis", "regions": "all", "json": False, "render": None, "settle_s": 0.3, "backend": "mujoco", "device": "cpu"}
    return argparse.Namespace(**{**base, **kw})


def test_env_check_command_prints_json_and_rejects_unknown_names(capsys):
    import json

    from tactile.sim.envcheck import main

    assert main(_args(object="golf", regions="fingertips,THpalm", json=True)) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["object"] == "golf" and out["active_regions"] == ["FFdis", "MFdis", "RFdis", "LFdis", "THdis", "THpalm"]
    assert abs(-out["total_force_world_N"][2] - out["weight_N"]) < 0.02 * out["weight_N"]
    assert main(_args(object="tenis")) == 2
    assert "tennis, golf" in capsys.readouterr().err
    assert main(_args(regions="FFdsi")) == 2
    assert "did you mean `FFdis`" in capsys.readouterr().err


def test_env_check_render_writes_a_png(tmp_path):
    import ctypes.util
    import os
    import subprocess
    import sys

    if ctypes.util.find_library("OSMesa") is None:
        pytest.skip("libOSMesa is not installed (apt-get install libosmesa6)")
    png = tmp_path / "regions.png"
    env = {**os.environ, "MUJOCO_GL": "osmesa"}
    cmd = [sys.executable, "-m", "tactile", "env-check", "--settle-s", "0.05", "--render", str(png)]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


@pytest.mark.parametrize("obj", ["golf", "tennis"])
def test_resting_readings_stand_above_the_default_tactile_noise_and_exploring_forces_under_the_clip(obj: str) -> None:
    # The lightest catalog object (the 10.8 g golf ball) must be felt through the noise at rest,
    # and the observation's clip must hold the forces of an exploring hand (docs/environment.md).
    from tactile.sim.task import TaskConfig

    cfg = TaskConfig()
    env = make_batch_env({"name": obj}, ["all"], core.NUM_REGIONS, 4, 0, {"tactile_noise_force": 0.0, "tactile_noise_torque": 0.0})
    rest = []
    for t in range(40):
        env.step(np.zeros((4, env.action_dim)))
        if t >= 20:
            rest.append(np.linalg.norm(np.asarray(env.wrench)[:, :, :3], axis=-1))
    touching = np.array(rest)[np.array(rest) > 1e-3]
    noise = float(np.mean(np.linalg.norm(np.random.default_rng(0).normal(0.0, cfg.tactile_noise_force, (4000, 3)), axis=1)))
    assert np.median(touching) > 2 * noise, (np.median(touching), noise)
    rng = np.random.default_rng(0)
    peak = 0.0
    for _ in range(40):
        env.step(rng.uniform(-1.0, 1.0, (4, env.action_dim)))
        peak = max(peak, float(np.linalg.norm(np.asarray(env.wrench)[:, :, :3], axis=-1).max()))
    assert peak < cfg.clip_obs / cfg.tactile_force_scale, (peak, cfg.clip_obs / cfg.tactile_force_scale)
