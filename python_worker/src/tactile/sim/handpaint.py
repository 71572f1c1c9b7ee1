"""Values per region painted onto the MuJoCo Shadow Hand, rendered offscreen from the palm side.

The hand is drawn in a plain skin tone with its object and target hidden, on a neutral
background, by a camera that looks at the palm along its normal with the fingers pointing up and
the whole hand in view. Each region's patch (its box site: the palmar half of the link, where the
region's contacts are counted) is coloured by its value on the report's viridis scale, 0 to 1;
regions without a value (not in the configuration, fixed, not estimable) are not drawn, so their
links keep the skin tone. A link with one region is coloured whole (its mesh and its collision
shape, the surface the region senses); the palm's regions are their boxes on the palm.

Next to each PNG, ``<out>.json`` says where every region's centre is in the image (pixels from
the top left, ``null`` when it is outside or behind the camera) and what was painted, so that
``tactile report`` can label the regions and add a labelled colour bar.

Only the palm and the fingers are drawn (the wrist and its mount are hidden), so the picture is the
surface the regions cover. ``run_jobs`` renders a list of ``{"values": {"FFdis": 0.4, ...},
"out": "hand.png", "object": "golf", "size": [960, 1200]}``; the ``python -m tactile paint-hand``
command (``tactile.episodes.handforces``, which also paints a run's recorded forces, or with
``--reading sensed`` the readings as its policy sensed them) runs it for ``tactile report``. A headless machine needs an OpenGL context: ``MUJOCO_GL=osmesa``
(``apt-get install libosmesa6``) or ``MUJOCO_GL=egl``, set before MuJoCo is imported (this
module sets osmesa when nothing is set).
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import Any

if "MUJOCO_GL" not in os.environ and "mujoco" not in sys.modules:
    os.environ["MUJOCO_GL"] = "osmesa"

import mujoco
import numpy as np

from tactile.shared import core
from tactile.shared.fsio import atomic_write_bytes
from tactile.shared.png import write_png
from tactile.sim import constants as C
from tactile.sim.scene import ObjectSpec, build_scene

VIRIDIS = (
    np.array(
        [
            [0x44, 0x01, 0x54],
            [0x48, 0x28, 0x78],
            [0x3E, 0x49, 0x89],
            [0x31, 0x68, 0x8E],
            [0x26, 0x82, 0x8E],
            [0x1F, 0x9E, 0x89],
            [0x35, 0xB7, 0x79],
            [0x6E, 0xCE, 0x58],
            [0xB5, 0xDE, 0x2B],
            [0xFD, 0xE7, 0x25],
        ],
        dtype=float,
    )
    / 255.0
)
"""Viridis at ten evenly spaced points, the same table as the report's figures (``plots.rs``)."""
SKIN_RGBA = (0.93, 0.80, 0.69, 1.0)
"""The hand's plain skin tone."""
BACKGROUND = (244, 244, 242)
"""The neutral background (RGB), behind the hand where nothing is drawn."""
HEADLIGHT = (0.35, 0.45, 0.0)
"""Ambient, diffuse and specular of the head light (from the camera)."""
SCENE_LIGHT = (0.1, 0.25, 0.0)
"""Ambient, diffuse and specular of the scene's lights: with the head light they add up to about
one on a patch facing the camera, so the patches show the colours of the scale."""
SITE_GROW = 1.03
"""Region boxes are drawn slightly larger than the sensing box, so that they show on the link."""
SHOWN_GEOM_GROUPS = (1, 4)
"""Geom groups drawn: the hand's visual meshes (1) and its collision shapes (4), which close the
palm (its mesh is an open shell) and are the surfaces whose contacts the regions count."""
FIT_MARGIN = 1.08
"""The camera keeps this much room around the hand."""


def colour(t: float) -> tuple[float, float, float]:
    """The report's colour scale (viridis) at ``t`` in [0, 1]."""
    t = min(max(float(t), 0.0), 1.0) if math.isfinite(float(t)) else 0.0
    x = t * (len(VIRIDIS) - 1)
    i = min(int(x), len(VIRIDIS) - 2)
    f = x - i
    c = VIRIDIS[i] * (1 - f) + VIRIDIS[i + 1] * f
    return float(c[0]), float(c[1]), float(c[2])


def _body_subtree(model: mujoco.MjModel, name: str) -> set[int]:
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if root < 0:
        return set()
    out = {root}
    for b in range(model.nbody):
        p = b
        while p > 0:
            if p in out:
                out.add(b)
                break
            p = model.body_parentid[p]
    return out


def hand_bodies(model: mujoco.MjModel) -> set[int]:
    """The bodies drawn: the palm and everything under it (not the wrist or the mount)."""
    return _body_subtree(model, C.PALM_BODY)


def paint(model: mujoco.MjModel, values: dict[str, float | None]) -> None:
    """Colour ``model`` in place: the palm and fingers in skin tone, region patches by value,
    everything else (wrist, mount, object, target, floor) hidden, the lights evened out."""
    unknown = sorted(set(values) - set(core.region_names()))
    if unknown:
        raise ValueError(f"unknown regions {unknown}; expected {', '.join(core.region_names())}")
    hand = hand_bodies(model)
    for g in range(model.ngeom):
        model.geom_matid[g] = -1
        if model.geom_bodyid[g] in hand:
            model.geom_rgba[g] = SKIN_RGBA
        else:
            model.geom_rgba[g, 3] = 0.0
    model.vis.headlight.ambient[:] = HEADLIGHT[0]
    model.vis.headlight.diffuse[:] = HEADLIGHT[1]
    model.vis.headlight.specular[:] = HEADLIGHT[2]
    model.light_ambient[:] = SCENE_LIGHT[0]
    model.light_diffuse[:] = SCENE_LIGHT[1]
    model.light_specular[:] = SCENE_LIGHT[2]
    for s in range(model.nsite):
        model.site_rgba[s, 3] = 0.0
    per_body: dict[str, int] = {}
    for r in core.regions():
        per_body[r.body] = per_body.get(r.body, 0) + 1
    for r in core.regions():
        v = values.get(r.name)
        if v is None or not math.isfinite(float(v)):
            continue
        rgba = (*colour(v), 1.0)
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, r.body)
        if per_body[r.body] == 1 and b >= 0:
            # A link with one region: coloured whole (its mesh and its collision shape, the
            # surface the region senses).
            model.geom_rgba[model.geom_bodyid == b] = rgba
        else:
            # Several regions on one body (the palm): each its box on the surface.
            s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, r.site_name)
            model.site_rgba[s] = rgba
            model.site_size[s] = np.asarray(r.half_size) * SITE_GROW


class PalmCamera:
    """A free camera on the palm's normal, fingers up, framing every hand geom."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, width: int, height: int) -> None:
        palm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.PALM_BODY)
        rot = data.xmat[palm].reshape(3, 3)
        # The regions' boxes sit on the palm body's -y side (mjcf/regions.toml): that is the
        # palm's normal; the fingers point along the palm's +z.
        normal = -rot[:, 1]
        self.forward = -normal / np.linalg.norm(normal)
        fingers = rot[:, 2] - np.dot(rot[:, 2], self.forward) * self.forward
        self.up = fingers / np.linalg.norm(fingers)
        self.right = np.cross(self.forward, self.up)
        self.aspect = width / height
        self.tan_half = math.tan(math.radians(model.vis.global_.fovy) / 2.0)
        framed = _body_subtree(model, C.PALM_BODY)
        # The geoms drawn: in the palm's subtree, visible, in a group the render shows.
        geoms = [
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] in framed and model.geom_rgba[g, 3] > 0 and model.geom_group[g] in SHOWN_GEOM_GROUPS
        ]
        # The corners of every framed geom's bounding box, in the world.
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        corners = np.concatenate(
            [data.geom_xpos[g] + (model.geom_aabb[g, :3] + signs * model.geom_aabb[g, 3:]) @ data.geom_xmat[g].reshape(3, 3).T for g in geoms]
        )
        along_up, along_right = corners @ self.up, corners @ self.right
        mid_up, mid_right = (along_up.min() + along_up.max()) / 2, (along_right.min() + along_right.max()) / 2
        depth_mid = float(np.mean(corners @ self.forward))
        self.lookat = mid_up * self.up + mid_right * self.right + depth_mid * self.forward
        half_up, half_right = (along_up.max() - along_up.min()) / 2, (along_right.max() - along_right.min()) / 2
        near = float(np.max(corners @ -self.forward) + depth_mid)
        self.distance = FIT_MARGIN * max(half_up, half_right / self.aspect) / self.tan_half + near
        self.position = self.lookat - self.distance * self.forward

    def mjv(self) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat
        cam.distance = self.distance
        f = self.forward
        cam.elevation = math.degrees(math.asin(max(-1.0, min(1.0, f[2]))))
        if abs(f[2]) > 0.999:
            # Straight down (or up): MuJoCo's image up is then the azimuth's direction.
            cam.elevation = math.copysign(89.99, f[2])
            cam.azimuth = math.degrees(math.atan2(self.up[1], self.up[0]))
        else:
            cam.azimuth = math.degrees(math.atan2(f[1], f[0]))
        return cam

    def project(self, point: np.ndarray, width: int, height: int, cam_pos: np.ndarray, fwd: np.ndarray, up: np.ndarray) -> tuple[float, float] | None:
        """Pixel position (from the top left) of a world point, ``None`` if behind the camera or
        outside the image."""
        v = np.asarray(point) - cam_pos
        z = float(v @ fwd)
        if z <= 1e-9:
            return None
        right = np.cross(fwd, up)
        x = float(v @ right) / z / (self.tan_half * self.aspect)
        y = float(v @ up) / z / self.tan_half
        u, w = (x + 1.0) / 2.0 * width, (1.0 - y) / 2.0 * height
        if not (0.0 <= u < width and 0.0 <= w < height):
            return None
        return u, w


def render(values: dict[str, float | None], object_name: str = core.DEFAULT_OBJECT, width: int = 720, height: int = 800) -> np.ndarray:
    """The painted hand as an ``[height, width, 3]`` uint8 image."""
    return render_labelled(values, object_name, width, height)[0]


def render_labelled(values: dict[str, float | None], object_name: str = core.DEFAULT_OBJECT, width: int = 720, height: int = 800) -> tuple[np.ndarray, dict[str, Any]]:
    """The painted hand as an ``[height, width, 3]`` uint8 image, and where each region is in
    it: ``{"size": [w, h], "regions": {name: [u, v] or None}, "values": {...}}``."""
    model, _ = build_scene(ObjectSpec.from_catalog(object_name))
    paint(model, values)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # typically no OpenGL context
        raise RuntimeError(f"offscreen rendering failed ({e}); on a headless machine set MUJOCO_GL=osmesa (apt-get install libosmesa6) or MUJOCO_GL=egl") from e
    opt = mujoco.MjvOption()
    opt.sitegroup[:] = 0
    opt.sitegroup[C.REGION_SITE_GROUP] = 1
    opt.geomgroup[:] = 0
    for group in SHOWN_GEOM_GROUPS:
        opt.geomgroup[group] = 1
    cam = PalmCamera(model, data, width, height)
    try:
        renderer.update_scene(data, camera=cam.mjv(), scene_option=opt)
        for flag in (mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_FOG):
            renderer.scene.flags[flag] = 0
        img = renderer.render().copy()
        renderer.enable_depth_rendering()
        depth = renderer.render().copy()
        renderer.disable_depth_rendering()
        # MuJoCo keeps one camera per eye (apart by the model's ipd); a mono image is seen
        # from their average.
        eyes = [renderer.scene.camera[i] for i in range(2)]
        cam_pos = np.mean([np.array(e.pos) for e in eyes], axis=0)
        fwd, up = np.array(eyes[0].forward), np.array(eyes[0].up)
    finally:
        renderer.close()
    # Nothing drawn there: the neutral background.
    img[depth >= depth.max() * 0.999] = BACKGROUND
    where: dict[str, list[float] | None] = {}
    for r in core.regions():
        s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, r.site_name)
        p = cam.project(data.site_xpos[s], width, height, cam_pos, fwd, up)
        where[r.name] = None if p is None else [round(p[0], 1), round(p[1], 1)]
    return img, {"size": [width, height], "regions": where, "values": {r: values.get(r) for r in core.region_names()}}


def run_jobs(jobs: list[dict[str, Any]]) -> None:
    """Render each ``{"values", "out", "object", "size"}`` job: the PNG and its ``.json`` beside
    it (``size``, ``[width, height]`` in pixels, defaults to 720 x 800; other keys of the job,
    such as ``scale`` and ``range``, are copied into the ``.json``)."""
    for job in jobs:
        width, height = job.get("size", (720, 800))
        img, where = render_labelled(job["values"], job.get("object", core.DEFAULT_OBJECT), int(width), int(height))
        where.update({k: v for k, v in job.items() if k not in ("values", "out", "object", "size")})
        write_png(str(job["out"]), img)
        atomic_write_bytes(Path(f"{job['out']}.json"), json.dumps(where, indent=1).encode("utf-8"))


