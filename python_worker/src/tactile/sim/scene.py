"""Compose the MuJoCo scene of one run: the Gymnasium-Robotics Shadow Hand, 19 region sensors, the
run's object and a mocap target.

The hand comes from the installed ``gymnasium_robotics`` package (never copied into the repo) and
is edited with ``mujoco.MjSpec``:

- one box site per region (group 4) inside the region's body, and one native ``contact`` sensor per
  region (``site`` = the box, ``geom2`` = the link's collision geom, ``data="found force torque
  pos"``, ``reduce="netforce"``), see docs/environment.md;
- optionally a second set of sensors with ``body2="object"`` (hand-object contacts only);
- the stock egg is replaced by the run's object (sphere, ellipsoid or box with its MuJoCo size and
  mass, shell inertia for the hollow tennis ball, an explicit inertial with a centre-of-mass offset,
  geom priority 1 so that the object's friction is the contact friction);
- the target becomes a mocap body with a translucent, non-colliding copy of the object shape.

``build_scene`` returns the compiled model and the XML text (``spec.to_xml()`` with absolute mesh
and texture directories, so the file loads anywhere); ``scene_hash`` is the sha256 of that text.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import math
import os
from typing import Any

import mujoco
import numpy as np

from tactile.shared import core
from tactile.sim import constants as C

_SHAPES = {name: getattr(mujoco.mjtGeom, f"mjGEOM_{name.upper()}") for name in core.object_shapes()}
"""The MuJoCo geom type of each object shape the core knows."""


class SceneError(RuntimeError):
    """The scene could not be composed or compiled; the message carries MuJoCo's own text."""


class ObjectSpec:
    """The run's object: the run spec's ``object``, declared and checked by the Rust core
    (``ObjectSpec`` in ``orchestrator/core/src/spec.rs``). Read-only; sizes are MuJoCo sizes in
    metres, ``hold_region`` the catalog's (see ``mjcf/objects.toml``)."""

    __slots__ = ("_values",)

    def __init__(self, values: dict[str, Any]) -> None:
        object.__setattr__(self, "_values", core.validate_object_spec(values))

    @staticmethod
    def from_dict(d: dict[str, Any]) -> ObjectSpec:
        """A run-spec ``object`` dict; fields it leaves out are taken from the catalog entry of the
        same name. Unknown fields and bad values raise ``ValueError`` (from the core)."""
        if "name" not in d:
            raise ValueError("object spec needs a `name`")
        if d["name"] not in core.object_names() and "shape" not in d:
            core.object_kind(d["name"])  # raises, naming the catalog objects
        base = core.object_spec(d["name"]) if d["name"] in core.object_names() else {}
        return ObjectSpec({**base, **{k: v for k, v in d.items() if k != "note"}})

    @staticmethod
    def from_catalog(name: str, com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> ObjectSpec:
        """The catalog object ``name`` (``ValueError`` listing the valid names otherwise)."""
        return ObjectSpec({**core.object_spec(name), "com_offset": list(com_offset)})

    def __getattr__(self, name: str) -> Any:
        try:
            value = self._values[name]
        except KeyError:
            raise AttributeError(f"an object spec has no field `{name}`") from None
        return tuple(tuple(v) if isinstance(v, list) else v for v in value) if isinstance(value, list) else value

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("object specs are read-only")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ObjectSpec) and other._values == self._values

    def __hash__(self) -> int:
        return hash(json.dumps(self._values, sort_keys=True))

    def __repr__(self) -> str:
        return f"ObjectSpec({self._values!r})"

    def as_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(self._values))


def asset_path() -> str:
    """Absolute path of ``manipulate_egg.xml`` in the installed ``gymnasium_robotics``."""
    # Located without importing the package (its import registers every env and prints notices).
    found = importlib.util.find_spec("gymnasium_robotics")
    if found is None or not found.submodule_search_locations:
        raise SceneError("gymnasium_robotics is not installed; it provides the Shadow Hand assets")
    return os.path.join(list(found.submodule_search_locations)[0], C.HAND_ASSET_DIR, C.SCENE_FILE)


def shape_inertia(spec: ObjectSpec) -> np.ndarray:
    """Diagonal inertia (about the geometric centre, in the geom frame) of the object shape with
    the object's mass, as MuJoCo computes it (uniform solid, or thin shell when ``spec.shell``)."""
    s = mujoco.MjSpec()
    b = s.worldbody.add_body(name="probe")
    b.add_freejoint()
    g = b.add_geom(type=_SHAPES[spec.shape], size=list(spec.size), mass=spec.mass)
    if spec.shell:
        g.typeinertia = mujoco.mjtGeomInertia.mjINERTIA_SHELL
    m = s.compile()
    return np.array(m.body_inertia[1], dtype=float)


def com_inertia(inertia_centre: np.ndarray, mass: float, com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal inertia and its frame quaternion (wxyz) about a centre of mass at ``com``.

    The inertia about the geometric centre is kept (parallel-axis theorem:
    ``I_com = I_centre - m (|c|^2 E - c c^T)``), as for a ball with a weight moved inside it. When
    the offset is too large for that to stay a physical inertia (positive, triangle inequality;
    about |c| > 0.8 r for a shell), the shape's own inertia is used about the offset CoM instead.
    Used at build time and by the per-episode randomiser."""
    c = np.asarray(com, dtype=float)
    full = np.diag(inertia_centre) - mass * (float(c @ c) * np.eye(3) - np.outer(c, c))
    vals, vecs = np.linalg.eigh(full)
    if vals.min() <= 0 or 2.0 * vals.max() > vals.sum() * (1.0 + 1e-9):
        return np.asarray(inertia_centre, dtype=float).copy(), np.array([1.0, 0.0, 0.0, 0.0])
    if np.linalg.det(vecs) < 0:
        vecs[:, 0] = -vecs[:, 0]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, vecs.reshape(-1))
    return vals, quat


def _set_shape(geom: Any, spec: ObjectSpec) -> None:
    geom.type = _SHAPES[spec.shape]
    geom.size = list(spec.size)


def add_region_sites(spec: mujoco.MjSpec) -> None:
    """One box site per catalog region, inside the region's body (group 4, translucent red)."""
    for r in core.regions():
        body = spec.body(r.body)
        if body is None:
            raise SceneError(f"region {r.name}: body `{r.body}` is not in the hand model")
        body.add_site(
            name=r.site_name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=list(r.pos),
            size=list(r.half_size),
            group=C.REGION_SITE_GROUP,
            rgba=list(C.REGION_SITE_RGBA),
        )


def add_region_sensors(spec: mujoco.MjSpec, object_sensors: bool = False) -> None:
    """One contact sensor per region (geom mode: contacts of the link's collision geom inside the
    box, force on the hand). With ``object_sensors`` a second set matches ``body2=object`` (any hand
    geom in the box touching the object; it reports the force on the object)."""
    intprm = [C.CONTACT_DATASPEC, C.CONTACT_REDUCE_NETFORCE, 1]
    for r in core.regions():
        if spec.geom(r.geom) is None:
            raise SceneError(f"region {r.name}: geom `{r.geom}` is not in the hand model")
        spec.add_sensor(
            name=r.site_name,
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=r.site_name,
            reftype=mujoco.mjtObj.mjOBJ_GEOM,
            refname=r.geom,
            intprm=intprm,
        )
    if object_sensors:
        for r in core.regions():
            spec.add_sensor(
                name=core.REGION_OBJECT_SENSOR_PREFIX + r.name,
                type=mujoco.mjtSensor.mjSENS_CONTACT,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                objname=r.site_name,
                reftype=mujoco.mjtObj.mjOBJ_BODY,
                refname=C.OBJECT_BODY,
                intprm=intprm,
            )


def set_object(spec: mujoco.MjSpec, obj: ObjectSpec) -> None:
    """Replace the stock egg by ``obj`` and turn the target into a mocap copy of it."""
    body = spec.body(C.OBJECT_BODY)
    geom = spec.geom(C.OBJECT_GEOM)
    if body is None or geom is None:
        raise SceneError(f"the scene has no `{C.OBJECT_BODY}` body/geom")
    hidden = spec.geom(C.OBJECT_HIDDEN_GEOM)
    if hidden is not None:
        spec.delete(hidden)
    # ... and its material and 500x3000 texture (4.5 MB in every per-env model copy otherwise)
    for mat_name, tex_name in ((C.OBJECT_HIDDEN_MATERIAL, C.OBJECT_HIDDEN_TEXTURE),):
        mat, tex = spec.material(mat_name), spec.texture(tex_name)
        if mat is not None:
            spec.delete(mat)
        if tex is not None:
            spec.delete(tex)
    _set_shape(geom, obj)
    geom.mass = obj.mass
    geom.priority = 1  # the object's friction wins over the hand's (MuJoCo's max rule otherwise)
    geom.friction = [obj.friction, 0.005, 0.0001]
    if obj.shell:
        geom.typeinertia = mujoco.mjtGeomInertia.mjINERTIA_SHELL
    # Explicit inertial: mass, centre of mass offset and the inertia about it.
    centre_inertia = shape_inertia(obj)
    vals, quat = com_inertia(centre_inertia, obj.mass, np.asarray(obj.com_offset))
    body.explicitinertial = True
    body.mass = obj.mass
    body.ipos = list(obj.com_offset)
    body.iquat = quat.tolist()
    body.inertia = vals.tolist()
    # Not "simple" (MuJoCo's fast path for bodies whose CoM sits at the origin): the CoM and the
    # inertia frame are edited per episode (otherwise MuJoCo ignores an offset centre of mass).
    body.simple = 0

    target = spec.body(C.TARGET_BODY)
    tjoint = spec.joint(C.TARGET_JOINT)
    if tjoint is not None:
        spec.delete(tjoint)
    target.mocap = True
    tgeom = spec.geom(C.TARGET_GEOM)
    _set_shape(tgeom, obj)
    tgeom.contype = 0
    tgeom.conaffinity = 0
    tgeom.mass = 0
    tgeom.rgba = [1.0, 1.0, 1.0, 0.35]
    if tgeom.material:
        mat = spec.material(tgeom.material)
        if mat is not None:  # the material's colour wins over the geom's in rendering
            mat.rgba = [1.0, 1.0, 1.0, 0.35]


INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
"""``task.integrator`` names to MuJoCo's integrators."""


def compose(obj: ObjectSpec, object_sensors: bool = False, timestep: float | None = None, integrator: str | None = None) -> mujoco.MjSpec:
    """The edited spec (not compiled); ``timestep`` and ``integrator`` (``task.physics_dt`` and
    ``task.integrator``) replace the asset's ``<option>`` where given."""
    path = asset_path()
    if not os.path.exists(path):
        raise SceneError(f"hand asset not found at {path}; is gymnasium-robotics installed?")
    spec = mujoco.MjSpec.from_file(path)
    base = os.path.dirname(path)
    spec.meshdir = os.path.normpath(os.path.join(base, spec.meshdir))
    spec.texturedir = os.path.normpath(os.path.join(base, spec.texturedir))
    spec.modelname = f"tactile_shadowhand_{obj.name}"
    add_region_sites(spec)
    add_region_sensors(spec, object_sensors=object_sensors)
    set_object(spec, obj)
    if timestep is not None:
        spec.option.timestep = timestep
    if integrator is not None:
        spec.option.integrator = INTEGRATORS[integrator]
    for name in C.ZERO_MARGIN_GEOMS:
        geom = spec.geom(name)
        if geom is None:
            raise SceneError(f"the hand asset has no geom `{name}`; is gymnasium-robotics 1.4.2 installed?")
        geom.margin = 0.0
    return spec


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile, turning MuJoCo's failure into a ``SceneError`` that shows MuJoCo's message."""
    try:
        return spec.compile()
    except Exception as e:  # mujoco raises ValueError with the compiler's text
        raise SceneError(f"MuJoCo could not compile the scene: {e}") from e


def build_scene(
    object_spec: dict[str, Any] | ObjectSpec, object_sensors: bool = False, timestep: float | None = None, integrator: str | None = None
) -> tuple[mujoco.MjModel, str]:
    """Compose and compile the scene for ``object_spec`` (a run-spec ``object`` dict or an
    ``ObjectSpec``), with the asset's physics step and integrator unless ``timestep``/``integrator``
    are given. Returns ``(model, xml_text)``; the XML loads on its own (absolute asset dirs)."""
    obj = object_spec if isinstance(object_spec, ObjectSpec) else ObjectSpec.from_dict(object_spec)
    spec = compose(obj, object_sensors=object_sensors, timestep=timestep, integrator=integrator)
    model = compile_spec(spec)
    xml = spec.to_xml()
    return model, xml


def scene_hash(xml_text: str) -> str:
    """sha256 (hex) of the scene XML text."""
    return hashlib.sha256(xml_text.encode("utf-8")).hexdigest()


def volume(obj: ObjectSpec) -> float:
    """Volume of the object shape in m^3 (used by checks and docs)."""
    a, b, c = obj.size
    if obj.shape == "sphere":
        return 4.0 / 3.0 * math.pi * a**3
    if obj.shape == "ellipsoid":
        return 4.0 / 3.0 * math.pi * a * b * c
    return 8.0 * a * b * c
