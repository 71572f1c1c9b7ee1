"""What fewer, longer physics steps do to the hand (issue: the physics step's cost, validated).

Today every 50 ms control step is 25 physics steps of 2 ms with MuJoCo's Euler integrator. This
script runs the same scripted scenes with other step sizes and integrators on MuJoCo's C engine and
compares them with today's, from one invocation:

- ``rest``: the tennis ball dropped 1 cm onto the open hand, 1.5 s: the region forces summed in the
  world frame over m·g, and where the ball comes to rest (mm from today's);
- ``drop``: the ball's height every control step of the first 0.5 s (largest gap to today's, mm);
- ``grasp``: from rest, the fingers close to 60 % of their range for 1 s: where the ball ends (mm
  from today's) and the summed region force (relative to today's);
- ``random``: the tactile env (default task, randomisation on) with 8 envs under random actions
  for 100 control steps: MuJoCo's warnings, the deepest contact penetration (mm), the drops, and
  the mean summed region force (N);
- ``warnings``: MuJoCo's warning counters (instability, bad qacc) over the scripted scenes;
- ``cost``: CPU seconds per control step (median of ``--repeats``), and its ratio to today's.

A variant ``passes`` when the resting force is within 1 % of m·g, the ball rests within 1 mm of
today's position, the grasp ends within 5 mm and 10 % of force of today's, MuJoCo raised no
warning, and under random actions no contact sinks deeper than twice today's deepest. A short learning curve is the last check before a step size is offered; this script does
not train. Prints one JSON object::

    python benchmarks/step_cost.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import mujoco
import numpy as np

from common import emit, log, spread

VARIANTS = {
    "euler_2ms": (0.002, mujoco.mjtIntegrator.mjINT_EULER),
    "implicitfast_2ms": (0.002, mujoco.mjtIntegrator.mjINT_IMPLICITFAST),
    "implicitfast_5ms": (0.005, mujoco.mjtIntegrator.mjINT_IMPLICITFAST),
    "euler_5ms": (0.005, mujoco.mjtIntegrator.mjINT_EULER),
    "implicitfast_10ms": (0.010, mujoco.mjtIntegrator.mjINT_IMPLICITFAST),
}
"""name -> (physics step s, integrator); ``euler_2ms`` is today's."""
CONTROL_DT = 0.05


class Scene:
    """The tennis-ball scene with one variant's step size and integrator."""

    def __init__(self, dt: float, integrator: int) -> None:
        from tactile.sim import constants as C
        from tactile.sim.envcheck import open_hand_ctrl, palm_surface_z
        from tactile.sim.scene import ObjectSpec, build_scene
        from tactile.sim.sensors import RegionLayout

        spec = ObjectSpec.from_catalog("tennis")
        self.m, _ = build_scene(spec)
        self.m.opt.timestep = dt
        self.m.opt.integrator = integrator
        self.substeps = int(round(CONTROL_DT / dt))
        self.layout = RegionLayout.from_model(self.m)
        self.d = mujoco.MjData(self.m)
        self.q = int(self.m.jnt_qposadr[mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, C.OBJECT_JOINT)])
        body = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_BODY, C.OBJECT_BODY)
        self.weight = float(self.m.body_mass[body] * np.linalg.norm(self.m.opt.gravity))
        self.d.ctrl[:] = open_hand_ctrl(self.m)
        mujoco.mj_forward(self.m, self.d)
        self.d.qpos[self.q + 2] = palm_surface_z(self.m, self.d) + spec.size[0] + 0.01
        self.d.mocap_pos[0] = self.d.qpos[self.q : self.q + 3] + np.array([0.12, 0.0, 0.02])

    def control_steps(self, n: int) -> list[np.ndarray]:
        out = []
        for _ in range(n):
            mujoco.mj_step(self.m, self.d, nstep=self.substeps)
            out.append(self.d.qpos[self.q : self.q + 3].copy())
        return out

    def region_force(self) -> np.ndarray:
        from tactile.sim.sensors import read_regions, world_force

        w = read_regions(self.m, self.d, self.layout, "skin")
        return world_force(w, self.d.site_xmat[self.layout.site_ids]).sum(axis=0)

    def warnings(self) -> int:
        return int(sum(w.number for w in self.d.warning))


def run_scenes(dt: float, integrator: int) -> dict[str, Any]:
    s = Scene(dt, integrator)
    drop = s.control_steps(10)  # 0.5 s
    s.control_steps(20)  # to 1.5 s
    rest_pos = s.d.qpos[s.q : s.q + 3].copy()
    rest_force = s.region_force()
    lo, hi = s.m.actuator_ctrlrange[:, 0], s.m.actuator_ctrlrange[:, 1]
    s.d.ctrl[:] = np.clip(0.6 * hi, lo, hi)
    s.control_steps(20)  # 1 s of closing
    return {
        "drop_z": [float(p[2]) for p in drop],
        "rest_pos": rest_pos,
        "rest_force_over_weight": float(-rest_force[2] / s.weight),
        "grasp_pos": s.d.qpos[s.q : s.q + 3].copy(),
        "grasp_force": float(np.linalg.norm(s.region_force())),
        "warnings": s.warnings(),
    }


def random_actions(dt: float, integrator: int, envs: int, steps: int) -> dict[str, float]:
    """The tactile env under random actions with this step size (same seed for every variant)."""
    from tactile.sim.factory import make_batch_env

    name = mujoco.mjtIntegrator(integrator).name.removeprefix("mjINT_").lower()
    env = make_batch_env({"name": "tennis"}, ["all"], 19, envs, 0, {"physics_dt": dt, "integrator": name})
    assert env.substeps == int(round(CONTROL_DT / dt))
    env.reset(0)
    datas = env.physics.datas  # type: ignore[attr-defined]  # MuJoCo's C engine: one MjData per world
    rng = np.random.default_rng(1)
    deepest, drops, force = 0.0, 0, []
    for _ in range(steps):
        r = env.step(rng.uniform(-1.0, 1.0, (envs, 20)).astype(np.float32))
        drops += int(r.dropped.sum())
        force.append(float(np.linalg.norm(env.wrench[..., :3], axis=-1).sum(axis=1).mean()))
        for d in datas:
            if d.ncon:
                deepest = max(deepest, float(-min(c.dist for c in d.contact[: d.ncon])))
    return {
        "warnings": int(sum(w.number for d in datas for w in d.warning)),
        "deepest_penetration_mm": round(deepest * 1e3, 3),
        "drops": drops,
        "mean_region_force_N": round(float(np.mean(force)), 4),
    }


def cost(dt: float, integrator: int, repeats: int, steps: int) -> dict[str, float]:
    """CPU seconds per control step, the ball on the closing hand (contacts on)."""
    times = []
    for _ in range(repeats):
        s = Scene(dt, integrator)
        s.control_steps(30)
        lo, hi = s.m.actuator_ctrlrange[:, 0], s.m.actuator_ctrlrange[:, 1]
        s.d.ctrl[:] = np.clip(0.6 * hi, lo, hi)
        t0 = time.process_time()
        s.control_steps(steps)
        times.append((time.process_time() - t0) / steps)
    return spread(times, 6)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--steps", type=int, default=40, help="control steps per cost timing")
    p.add_argument("--quick", action="store_true")
    a = p.parse_args()
    if a.quick:
        a.repeats, a.steps = 1, 5
    results = {}
    for name, (dt, integ) in VARIANTS.items():
        log(f"step_cost: {name}")
        results[name] = (run_scenes(dt, integ), cost(dt, integ, a.repeats, a.steps), random_actions(dt, integ, 8, 100 if not a.quick else 5))
    ref, ref_cost, ref_random = results["euler_2ms"]
    out: dict[str, Any] = {"control_dt": CONTROL_DT, "reference": "euler_2ms", "variants": {}}
    for name, (r, c, rand) in results.items():
        dt, integ = VARIANTS[name]
        rest_mm = float(np.linalg.norm(r["rest_pos"] - ref["rest_pos"]) * 1e3)
        grasp_mm = float(np.linalg.norm(r["grasp_pos"] - ref["grasp_pos"]) * 1e3)
        grasp_rel = abs(r["grasp_force"] / ref["grasp_force"] - 1.0) if ref["grasp_force"] > 0 else float("nan")
        row = {
            "timestep": dt,
            "integrator": mujoco.mjtIntegrator(integ).name.removeprefix("mjINT_").lower(),
            "substeps": int(round(CONTROL_DT / dt)),
            "rest_force_over_weight": round(r["rest_force_over_weight"], 4),
            "rest_mm_from_reference": round(rest_mm, 3),
            "drop_max_mm_from_reference": round(float(np.max(np.abs(np.array(r["drop_z"]) - ref["drop_z"])) * 1e3), 3),
            "grasp_mm_from_reference": round(grasp_mm, 3),
            "grasp_force_N": round(r["grasp_force"], 4),
            "grasp_force_rel_to_reference": round(grasp_rel, 4),
            "warnings": r["warnings"],
            "random": rand,
            "cpu_s_per_control_step": c,
            "speedup": round(ref_cost["median"] / c["median"], 3),
        }
        row["passes"] = bool(
            abs(row["rest_force_over_weight"] - 1.0) <= 0.01 and rest_mm <= 1.0 and grasp_mm <= 5.0 and grasp_rel <= 0.10 and r["warnings"] == 0
            and rand["warnings"] == 0 and rand["deepest_penetration_mm"] <= 2.0 * ref_random["deepest_penetration_mm"]
        )
        out["variants"][name] = row
    emit(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
