"""The hand's visual meshes, the object and the region boxes, read from a compiled MuJoCo model.

The meshes are the STL files of the installed ``gymnasium_robotics`` package, as MuJoCo compiled
them into the model (``mesh_vert`` / ``mesh_face``). Each visual geom of a hand body (group 1,
name ``robot0:V_...``; the MJCF class ``robot0:D_Vizual``) is moved into its body's frame with the
geom's pose in the body (``geom_pos`` / ``geom_quat``), and all visual geoms of one body are merged
into one triangle mesh. Box geoms (the thumb's base and hub) become box meshes. A viewer then logs
each body's mesh once and poses the body per step with the recorded world -> body transform.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tactile.shared import core
from tactile.shared.runfolder import RunPaths

VISUAL_GROUP = 1
"""Geom group of the Shadow Hand's visual geoms (class ``robot0:D_Vizual``)."""


@dataclass
class BodyMesh:
    """One hand body's visual geometry, in the body frame (m)."""

    body: str
    vertices: np.ndarray  # [V, 3] float32
    triangles: np.ndarray  # [F, 3] uint32
    normals: np.ndarray  # [V, 3] float32


@dataclass
class SceneGeometry:
    """What a viewer needs of the compiled scene."""

    bodies: dict[str, BodyMesh] = field(default_factory=dict)
    region_half_size: dict[str, np.ndarray] = field(default_factory=dict)
    """Region name (``FFdis``) -> half-sizes of its box site (m)."""
    object_com: np.ndarray | None = None
    """Object centre of mass in the object frame (m; ``body_ipos``, the nominal value)."""
    object_geom_pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    object_geom_quat: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    source: str = ""
    """Where the model came from (``scene.xml``, rebuilt from ``spec.json``)."""


def rotation_wxyz(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a (w, x, y, z) quaternion (normalised first)."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit length; zero for unused vertices)."""
    v = vertices.astype(np.float64)
    tri = triangles.astype(np.int64)
    face_n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, tri[:, k], face_n)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.where(norm > 0, norm, 1.0)).astype(np.float32)


_BOX_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
_BOX_TRIS = np.array(
    [
        [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],  # -x, +x
        [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],  # -y, +y
        [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],  # -z, +z
    ],
    dtype=np.uint32,
)  # fmt: skip


def box_mesh(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A closed box of half-sizes ``half`` centred at the origin: (vertices, triangles)."""
    return _BOX_CORNERS * np.asarray(half, dtype=np.float64), _BOX_TRIS.copy()


def hand_meshes(model: Any, prefix: str = "robot0:") -> dict[str, BodyMesh]:
    """The merged visual mesh of every hand body with visual geoms, keyed by body name."""
    import mujoco

    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for g in range(model.ngeom):
        if int(model.geom_group[g]) != VISUAL_GROUP:
            continue
        body = model.body(int(model.geom_bodyid[g])).name
        if not body.startswith(prefix):
            continue
        gtype = int(model.geom_type[g])
        if gtype == mujoco.mjtGeom.mjGEOM_MESH:
            mid = int(model.geom_dataid[g])
            va, vn = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
            fa, fn = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
            verts = np.asarray(model.mesh_vert[va : va + vn], dtype=np.float64)
            tris = np.asarray(model.mesh_face[fa : fa + fn], dtype=np.uint32)
        elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
            verts, tris = box_mesh(model.geom_size[g])
        else:
            continue  # the hand has no other visual primitive
        R = rotation_wxyz(model.geom_quat[g])
        verts = verts @ R.T + np.asarray(model.geom_pos[g], dtype=np.float64)
        parts.setdefault(body, []).append((verts, tris))
    out: dict[str, BodyMesh] = {}
    for body, pieces in parts.items():
        vs, ts, offset = [], [], 0
        for verts, tris in pieces:
            vs.append(verts)
            ts.append(tris + offset)
            offset += len(verts)
        v = np.concatenate(vs).astype(np.float32)
        t = np.concatenate(ts).astype(np.uint32)
        out[body] = BodyMesh(body=body, vertices=v, triangles=t, normals=vertex_normals(v, t))
    return out


def scene_geometry(model: Any, source: str = "") -> SceneGeometry:
    """Hand meshes, region box sizes and the object's centre of mass of a compiled scene."""
    import mujoco

    geo = SceneGeometry(bodies=hand_meshes(model), source=source)
    for s in range(model.nsite):
        name = model.site(s).name
        if name.startswith(core.REGION_SITE_PREFIX):
            geo.region_half_size[name[len(core.REGION_SITE_PREFIX) :]] = np.array(model.site_size[s], dtype=np.float64)
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    if b >= 0:
        geo.object_com = np.array(model.body_ipos[b], dtype=np.float64)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "object")
    if g >= 0:
        geo.object_geom_pos = np.array(model.geom_pos[g], dtype=np.float64)
        geo.object_geom_quat = np.array(model.geom_quat[g], dtype=np.float64)
    return geo


def load_scene_model(run_dir: Path | None, spec: dict[str, Any] | None) -> tuple[Any, str, list[str]]:
    """The run's compiled MuJoCo scene: ``scene.xml`` of the run folder when it loads, else the
    scene rebuilt from ``spec.json``'s object with ``tactile.sim.scene``. Returns ``(model or None,
    source, warnings)``."""
    import mujoco

    from tactile.sim.scene import SceneError, build_scene

    warnings: list[str] = []
    if run_dir is not None:
        xml = RunPaths(run_dir).scene
        if xml.is_file():
            try:
                return mujoco.MjModel.from_xml_path(os.fspath(xml)), os.fspath(xml), warnings
            except ValueError as e:  # mujoco's load error, e.g. mesh paths of another machine
                warnings.append(f"{xml} does not load here ({str(e).strip().splitlines()[0]}); rebuilding the scene")
    if spec is not None and isinstance(spec.get("object"), dict):
        try:
            model, _xml = build_scene(spec["object"])
            return model, "rebuilt from spec.json with tactile.sim.scene", warnings
        except (SceneError, ValueError) as e:
            warnings.append(f"could not rebuild the scene from spec.json ({e})")
    else:
        warnings.append("no scene.xml and no spec.json object; the hand is drawn as points")
    return None, "", warnings
