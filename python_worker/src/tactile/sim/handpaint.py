"""Region importance painted onto the MuJoCo Shadow Hand, rendered offscreen.

Each region's box site (the patch whose contacts the region reports) is coloured by its value
(0 least, 1 most; the report's viridis-like scale), the hand keeps its own materials, the
object and target are hidden, and the palm is seen from above as the hand lies open. Regions
without a value (fixed or not estimable) are drawn dark grey. A colour bar runs along the bottom.

``python -m tactile.sim.handpaint --jobs FILE.json`` renders a list of
``{"values": {"FFdis": 0.4, ...}, "out": "hand.png", "object": "tennis"}`` (what ``tactile
report`` writes); ``--values JSON --out FILE.png`` renders one. A headless machine needs an
OpenGL context: ``MUJOCO_GL=osmesa`` (``apt-get install libosmesa6``) or ``MUJOCO_GL=egl``,
set before MuJoCo is imported (this module sets osmesa when nothing is set).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

if "MUJOCO_GL" not in os.environ and "mujoco" not in sys.modules:
    os.environ["MUJOCO_GL"] = "osmesa"

import mujoco
import numpy as np

from tactile.shared import core
from tactile.shared.png import write_png
from tactile.sim import constants as C
from tactile.sim.scene import ObjectSpec, build_scene

_STOPS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float) / 255.0
HEADLIGHT = (0.15, 0.1, 0.0)
"""Ambient, diffuse and specular of the head light."""
SCENE_LIGHT = (0.2, 0.6, 0.0)
"""Ambient, diffuse and specular of the scene's lights: with the head light they add up to about
one on a patch facing up, so the patches show the colours of the scale."""
MISSING_RGBA = (0.25, 0.25, 0.25, 1.0)
LOOK_AHEAD = -0.115
"""Offset (m, world y) from the palm body's origin (at the wrist) to the middle of the hand."""
CAMERA_DISTANCE = 0.30
SITE_GROW = 1.12
"""Region boxes are drawn slightly larger than the sensing box so that they show through the link."""


def colour(t: float) -> tuple[float, float, float]:
    """The report's colour scale at ``t`` in [0, 1] (same stops as the Rust heat map)."""
    t = min(max(float(t), 0.0), 1.0) * 4.0
    i = min(int(t), 3)
    f = t - i
    c = _STOPS[i] * (1 - f) + _STOPS[i + 1] * f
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


def paint(model: mujoco.MjModel, values: dict[str, float | None]) -> None:
    """Colour ``model`` in place: region sites by value, object and target hidden."""
    unknown = sorted(set(values) - set(core.region_names()))
    if unknown:
        raise ValueError(f"unknown regions {unknown}; expected {', '.join(core.region_names())}")
    hidden = _body_subtree(model, C.OBJECT_BODY) | _body_subtree(model, C.TARGET_BODY)
    for g in range(model.ngeom):
        if model.geom_bodyid[g] in hidden:
            model.geom_rgba[g, 3] = 0.0
            model.geom_matid[g] = -1
    # A flatter light, so that the patches show the colours of the scale.
    model.vis.headlight.ambient[:] = HEADLIGHT[0]
    model.vis.headlight.diffuse[:] = HEADLIGHT[1]
    model.vis.headlight.specular[:] = HEADLIGHT[2]
    model.light_ambient[:] = SCENE_LIGHT[0]
    model.light_diffuse[:] = SCENE_LIGHT[1]
    model.light_specular[:] = SCENE_LIGHT[2]
    for r in core.regions():
        s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, r.site_name)
        v = values.get(r.name)
        model.site_rgba[s] = (*colour(v), 1.0) if v is not None else MISSING_RGBA
        model.site_size[s] = np.asarray(r.half_size) * SITE_GROW


def render(values: dict[str, float | None], object_name: str = "tennis", width: int = 800, height: int = 600) -> np.ndarray:
    """The painted hand as an ``[height, width, 3]`` uint8 image (with a colour bar)."""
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
    opt.sitegroup[C.REGION_SITE_GROUP] = 1
    cam = mujoco.MjvCamera()
    palm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.PALM_BODY)
    cam.lookat[:] = data.xpos[palm] + np.array([0.0, LOOK_AHEAD, 0.02])
    cam.distance = CAMERA_DISTANCE
    cam.azimuth = 90.0
    cam.elevation = -89.0
    renderer.update_scene(data, camera=cam, scene_option=opt)
    img = renderer.render().copy()
    renderer.close()
    # Colour bar along the bottom.
    bar_h = max(8, height // 40)
    x0, x1 = width // 5, width - width // 5
    for x in range(x0, x1):
        img[height - 2 * bar_h : height - bar_h, x] = (np.array(colour((x - x0) / max(1, x1 - x0 - 1))) * 255).astype(np.uint8)
    return img


def run_jobs(jobs: list[dict[str, Any]]) -> None:
    """Render each ``{"values", "out", "object"}`` job."""
    for job in jobs:
        img = render(job["values"], job.get("object", "tennis"))
        write_png(str(job["out"]), img)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tactile.sim.handpaint", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", help="JSON file with a list of jobs")
    p.add_argument("--values", help="JSON object region -> value in [0, 1] (or null)")
    p.add_argument("--out", help="PNG to write (with --values)")
    p.add_argument("--object", default="tennis")
    args = p.parse_args(argv)
    try:
        if args.jobs:
            with open(args.jobs, encoding="utf-8") as f:
                run_jobs(json.load(f))
        elif args.values and args.out:
            run_jobs([{"values": json.loads(args.values), "out": args.out, "object": args.object}])
        else:
            p.error("give --jobs FILE or --values JSON --out FILE.png")
    except (ValueError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
