"""Scene composition: region sites and sensors, the object swap, the mocap target, portable XML."""

from __future__ import annotations

import os

import mujoco
import numpy as np
import pytest

from tactile.shared import core
from tactile.sim import constants as C
from tactile.sim.scene import ObjectSpec, SceneError, build_scene, com_inertia, compile_spec, compose, scene_hash


@pytest.fixture(scope="module")
def tennis():
    return build_scene({"name": "tennis"})


def test_region_sites_and_sensors_follow_the_catalog(tennis):
    m, _ = tennis
    for r in core.regions():
        s = m.site(r.site_name)
        assert m.body(int(s.bodyid[0])).name == r.body
        assert s.type[0] == mujoco.mjtGeom.mjGEOM_BOX
        assert s.group[0] == C.REGION_SITE_GROUP
        np.testing.assert_allclose(s.pos, r.pos)
        np.testing.assert_allclose(s.size, r.half_size)
        sen = m.sensor(r.site_name)
        assert sen.type[0] == mujoco.mjtSensor.mjSENS_CONTACT
        assert sen.dim[0] == C.CONTACT_SENSOR_WIDTH
        assert sen.objtype[0] == mujoco.mjtObj.mjOBJ_SITE and sen.objid[0] == s.id
        assert sen.reftype[0] == mujoco.mjtObj.mjOBJ_GEOM and m.geom(int(sen.refid[0])).name == r.geom
    assert m.nsensor == 29 + 19


def test_tennis_ball_object_and_mocap_target(tennis):
    m, _ = tennis
    g = m.geom(C.OBJECT_GEOM)
    assert g.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
    assert g.size[0] == pytest.approx(0.035)
    assert g.priority[0] == 1
    assert g.friction[0] == pytest.approx(1.0)
    b = m.body(C.OBJECT_BODY)
    assert b.mass[0] == pytest.approx(0.058)
    # hollow shell: I = 2/3 m r^2
    np.testing.assert_allclose(b.inertia, 2.0 / 3.0 * 0.058 * 0.035**2, rtol=1e-6)
    assert m.joint(C.OBJECT_JOINT).type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, C.OBJECT_SITE) >= 0
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, C.OBJECT_HIDDEN_GEOM) < 0
    t = m.body(C.TARGET_BODY)
    assert t.mocapid[0] == 0 and m.nmocap == 1
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, C.TARGET_JOINT) < 0
    tg = m.geom(C.TARGET_GEOM)
    assert tg.contype[0] == 0 and tg.conaffinity[0] == 0
    assert tg.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE and tg.size[0] == pytest.approx(0.035)
    assert 0 < tg.rgba[3] < 1
    assert m.nq == 24 + 7  # the target no longer has a free joint


@pytest.mark.parametrize("name,gtype", [("ellipsoid", mujoco.mjtGeom.mjGEOM_ELLIPSOID), ("cube", mujoco.mjtGeom.mjGEOM_BOX)])
def test_other_shapes(name, gtype):
    m, _ = build_scene({"name": name})
    kind = core.object_kind(name)
    g = m.geom(C.OBJECT_GEOM)
    assert g.type[0] == gtype
    np.testing.assert_allclose(g.size, kind.size)
    assert m.body(C.OBJECT_BODY).mass[0] == pytest.approx(kind.mass)


def test_com_offset_keeps_the_inertia_about_the_centre():
    c = np.array([0.004, -0.002, 0.001])
    m, _ = build_scene({"name": "tennis", "com_offset": c.tolist()})
    b = m.body(C.OBJECT_BODY)
    np.testing.assert_allclose(b.ipos, c, atol=1e-12)
    Rm = np.zeros(9)
    mujoco.mju_quat2Mat(Rm, b.iquat)
    R = Rm.reshape(3, 3)
    I_com = R @ np.diag(b.inertia) @ R.T
    I_centre = I_com + 0.058 * (c @ c * np.eye(3) - np.outer(c, c))
    np.testing.assert_allclose(I_centre, np.eye(3) * 2.0 / 3.0 * 0.058 * 0.035**2, atol=1e-12)
    # an offset too large for a physical inertia about the centre falls back to the shape's own
    vals, quat = com_inertia(np.full(3, 1e-6), 1.0, np.array([0.05, 0.0, 0.0]))
    np.testing.assert_array_equal(vals, np.full(3, 1e-6))
    np.testing.assert_array_equal(quat, [1, 0, 0, 0])
    m3, _ = build_scene({"name": "tennis", "com_offset": [0.034, 0.0, 0.0]})
    assert np.all(m3.body(C.OBJECT_BODY).inertia > 0)


def test_xml_loads_from_anywhere_and_hash_is_stable(tennis, tmp_path):
    m, xml = tennis
    path = tmp_path / "elsewhere" / "scene.xml"
    path.parent.mkdir()
    path.write_text(xml)
    cwd = os.getcwd()
    try:
        os.chdir(tmp_path)
        m2 = mujoco.MjModel.from_xml_path(str(path))
    finally:
        os.chdir(cwd)
    assert (m2.nsensordata, m2.nbody, m2.ngeom, m2.nmesh) == (m.nsensordata, m.nbody, m.ngeom, m.nmesh)
    assert m2.body(C.OBJECT_BODY).mass[0] == pytest.approx(0.058)
    h = scene_hash(xml)
    assert len(h) == 64 and h == scene_hash(build_scene({"name": "tennis"})[1])
    assert h != scene_hash(build_scene({"name": "golf"})[1])


def test_bad_names_and_values():
    with pytest.raises(ValueError, match="tennis, golf, golf_real, softball"):
        build_scene({"name": "tenis"})
    with pytest.raises(ValueError, match="`sphere`, `ellipsoid`, `box`"):
        build_scene({"name": "x", "shape": "cone", "size": [0.01, 0, 0], "mass": 0.1})
    with pytest.raises(ValueError, match="unknown field `colour`"):
        ObjectSpec.from_dict({"name": "tennis", "colour": "yellow"})
    with pytest.raises(ValueError, match="mass"):
        build_scene({"name": "tennis", "mass": -1.0})


def test_compile_failure_shows_mujocos_message():
    spec = compose(ObjectSpec.from_catalog("tennis"))
    spec.add_sensor(
        name="bad",
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="region:FFdis",
        reftype=mujoco.mjtObj.mjOBJ_GEOM,
        refname="no_such_geom",
        intprm=[C.CONTACT_DATASPEC, C.CONTACT_REDUCE_NETFORCE, 1],
    )
    with pytest.raises(SceneError, match="no_such_geom"):
        compile_spec(spec)
