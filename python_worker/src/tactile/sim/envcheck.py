"""``python -m tactile env-check``: drop the object on the open hand, let it settle and print what
each region feels (force vector and magnitude in N), the summed contact force in the world frame
and the object's weight m*g; ``--json`` for machines, ``--render FILE.png`` for an offscreen image
with the region boxes drawn. Unknown object or region names exit with status 2.

The physics here is the run's scene without randomisation: hand at its open pose (all joint
targets at 0, clipped to the control ranges), object dropped ``spawn_clearance`` above the palm.
"""

from __future__ import annotations

import json
import os
import sys

# MuJoCo picks its OpenGL backend when it is first imported; a headless render needs OSMesa or EGL.
if "--render" in sys.argv and "MUJOCO_GL" not in os.environ and "mujoco" not in sys.modules:
    os.environ["MUJOCO_GL"] = "osmesa"
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from tactile.shared import core
from tactile.shared.png import write_png
from tactile.sim import constants as C
from tactile.sim.scene import ObjectSpec, SceneError, build_scene
from tactile.sim.sensors import RegionLayout, read_regions, world_force


@dataclass
class SettleResult:
    """Readings after the object has settled on the open hand."""

    object: str
    regions: list[str]
    wrench: np.ndarray
    """``[19, 6]`` site-frame force and torque on the hand, catalog order."""
    world_force: np.ndarray
    """``[19, 3]`` the same forces in the world frame."""
    total_force: np.ndarray
    """Sum over all 19 regions, world frame (force on the hand: about ``(0, 0, -m g)`` at rest)."""
    weight: float
    """m * |g| of the object, N."""
    object_pos: np.ndarray
    time: float
    model: mujoco.MjModel
    data: mujoco.MjData
    engine: dict[str, Any]
    """The engine that stepped it: ``{"backend": "mujoco"}`` or MuJoCo Warp's device and versions."""

    def as_json(self) -> dict[str, Any]:
        names = core.region_names()
        return {
            "object": self.object,
            "engine": self.engine,
            "active_regions": self.regions,
            "time_s": self.time,
            "object_pos": self.object_pos.tolist(),
            "weight_N": self.weight,
            "total_force_world_N": self.total_force.tolist(),
            "regions": {
                n: {
                    "force_N": self.wrench[k, :3].tolist(),
                    "torque_Nm": self.wrench[k, 3:].tolist(),
                    "magnitude_N": float(np.linalg.norm(self.wrench[k, :3])),
                    "active": n in self.regions,
                }
                for k, n in enumerate(names)
            },
        }


def open_hand_ctrl(model: mujoco.MjModel) -> np.ndarray:
    """Joint targets of the open, flat hand: 0 clipped to each actuator's range."""
    return np.clip(0.0, model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1])


def palm_surface_z(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "robot0:C_palm0")
    R = data.geom_xmat[g].reshape(3, 3)
    return float(data.geom_xpos[g, 2] + np.abs(R[2]) @ model.geom_size[g])


def drop_and_settle(
    obj: dict[str, Any] | ObjectSpec,
    settle_s: float = 1.0,
    regions: list[str] | None = None,
    clearance: float = 0.01,
    mode: str = "skin",
    backend: str = "mujoco",
    device: str = "cpu",
) -> SettleResult:
    """Drop ``obj`` ``clearance`` above the palm of the open hand and simulate ``settle_s`` seconds
    with MuJoCo's C engine (``backend="mujoco"``) or MuJoCo Warp on ``device`` (``"warp"``; the
    readings are then the device's ``sensordata`` and site frames, copied into the returned data)."""
    spec = obj if isinstance(obj, ObjectSpec) else ObjectSpec.from_dict(obj)
    active = core.resolve_regions(regions if regions is not None else ["all"])
    model, _ = build_scene(spec, object_sensors=mode == "object_native")
    data = mujoco.MjData(model)
    layout = RegionLayout.from_model(model)
    data.ctrl[:] = open_hand_ctrl(model)
    mujoco.mj_forward(model, data)
    jq = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, C.OBJECT_JOINT)]
    bound = spec.size[0] if spec.shape == "sphere" else float(np.linalg.norm(spec.size)) if spec.shape == "box" else max(spec.size)
    data.qpos[jq + 2] = palm_surface_z(model, data) + bound + clearance
    # the translucent target would hide the object in renders: park it beside the hand
    data.mocap_pos[0] = data.qpos[jq : jq + 3] + np.array([0.12, 0.0, 0.02])
    nstep = max(1, int(round(settle_s / model.opt.timestep)))
    engine: dict[str, Any] = {"backend": "mujoco", "device": "cpu", "mujoco": mujoco.__version__}
    if backend == "warp":
        engine = _settle_on_warp(model, data, nstep, device, mode)
    else:
        mujoco.mj_step(model, data, nstep=nstep)
    w = read_regions(model, data, layout, mode)
    wf = world_force(w, data.site_xmat[layout.site_ids])
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.OBJECT_BODY)
    return SettleResult(
        object=spec.name,
        regions=active,
        wrench=w,
        world_force=wf,
        total_force=wf.sum(axis=0),
        weight=float(model.body_mass[body] * np.linalg.norm(model.opt.gravity)),
        object_pos=data.qpos[jq : jq + 3].copy(),
        time=float(data.time),
        model=model,
        data=data,
        engine=engine,
    )


def _settle_on_warp(model: mujoco.MjModel, data: mujoco.MjData, nstep: int, device: str, mode: str) -> dict[str, Any]:
    """Step ``data``'s state ``nstep`` times on MuJoCo Warp; copy the state and the readings back."""
    from tactile.sim.physics_warp import overflow_names, step_one_world, warp_device, warp_summary

    if mode == "object":
        raise ValueError("touch mode `object` reads MuJoCo's contact list on the host; with --backend warp use skin or object_native")
    dev = warp_device(device)
    wd = step_one_world(model, data, nstep, device)
    bits = int(wd.overflow.numpy()[0])
    if bits:
        raise RuntimeError(f"MuJoCo Warp overflow ({', '.join(overflow_names(bits))}): contacts were dropped")
    for f in ("qpos", "qvel", "sensordata", "site_xpos", "xpos"):
        getattr(data, f)[...] = getattr(wd, f).numpy()[0]
    data.site_xmat[...] = wd.site_xmat.numpy()[0].reshape(-1, 9)
    data.time = float(wd.time.numpy()[0])
    versions = warp_summary()
    return {"backend": "warp", "device": str(dev), "mujoco_warp": versions["mujoco_warp"], "warp": versions["warp"], "contacts": int(wd.nacon.numpy()[0])}


def render_png(model: mujoco.MjModel, data: mujoco.MjData, path: str, width: int = 640, height: int = 480) -> None:
    """Offscreen image from above the palm with the region sites (group 4) visible."""
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as e:
        raise RuntimeError(
            f"no OpenGL context for offscreen rendering ({e}); set MUJOCO_GL=osmesa (apt-get install "
            "libosmesa6) or MUJOCO_GL=egl before starting Python"
        ) from e
    opt = mujoco.MjvOption()
    opt.sitegroup[C.REGION_SITE_GROUP] = 1
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [1.0, 0.89, 0.16]
    cam.distance = 0.42
    cam.azimuth = 90.0
    cam.elevation = -60.0
    renderer.update_scene(data, camera=cam, scene_option=opt)
    img = renderer.render()
    renderer.close()
    write_png(path, img)


def _print_text(r: SettleResult) -> None:
    p = r.engine
    engine = f"MuJoCo Warp {p['mujoco_warp']} (Warp {p['warp']}) on {p['device']}" if p["backend"] == "warp" else f"MuJoCo {p['mujoco']} (C engine, CPU)"
    print(f"physics: {engine}")
    print(f"object {r.object}: settled {r.time:.2f} s at {np.round(r.object_pos, 4).tolist()}")
    print(f"{'region':8s} {'active':6s} {'Fx':>9s} {'Fy':>9s} {'Fz':>9s} {'|F| N':>9s}")
    for k, name in enumerate(core.region_names()):
        f = r.wrench[k, :3]
        mark = "yes" if name in r.regions else ""
        print(f"{name:8s} {mark:6s} {f[0]:9.4f} {f[1]:9.4f} {f[2]:9.4f} {np.linalg.norm(f):9.4f}")
    t = r.total_force
    print(f"sum over regions (world frame, force on the hand): ({t[0]:.4f}, {t[1]:.4f}, {t[2]:.4f}) N")
    print(f"m*g = {r.weight:.4f} N; |sum|/(m*g) = {np.linalg.norm(t) / r.weight:.4f}")


def main(args: Any) -> int:
    """Entry point of ``python -m tactile env-check``."""
    try:
        obj = ObjectSpec.from_catalog(args.object or core.DEFAULT_OBJECT)
        regions = [s.strip() for s in str(args.regions).split(",") if s.strip()]
        core.resolve_regions(regions)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return core.EXIT_BAD_INPUT
    try:
        r = drop_and_settle(obj, settle_s=float(args.settle_s), regions=regions, backend=args.backend, device=args.device)
    except (SceneError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(r.as_json(), indent=2))
    else:
        _print_text(r)
    if args.render:
        try:
            render_png(r.model, r.data, args.render)
        except RuntimeError as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
        print(f"wrote {args.render}", file=sys.stderr)
    return 0
