"""How far a longer physics step takes the hand and the ball from a 1 ms reference, from the same
states and controls.

The task (default settings, tennis ball, randomisation on) is played at its 2 ms step under a policy
(``--policy random``: Gaussian actions of std ``--std``, clipped, the easy rungs' initial policy; or
``zero``), and after every control step each world's whole MuJoCo state (``mjSTATE_INTEGRATION``:
positions, velocities, warm start, time) is recorded with the controls and pushes of the next step.
Each variant (physics step × integrator) then replays every recorded pair open loop: the world's own
model (its randomised parameters) with the variant's ``timestep`` and ``integrator``, the state set,
the next step's controls applied for one 50 ms control step. Compared with the 1 ms Euler replay of
the same pair, over all pairs (median and 95th percentile):

- ``pos_mm``: the ball's position after the control step;
- ``rot_mrad``: its orientation;
- ``angvel``: its angular velocity, relative to the reference's mean magnitude;
- ``force``: the summed region force magnitude (``skin``), relative to the reference's mean;
- ``penetration_mm``: the deepest contact after the step (the reference's beside it);
- ``slip_mm_s``: the tangential speed of the ball against the hand at its contacts (the reference's
  beside it);
- ``cost``: CPU seconds per control step, relative to the 2 ms Euler replay.

**The tolerance is the task's own noise.** The row ``1 ms + action noise`` replays every pair at
1 ms with the controls perturbed by one draw of the task's per-step action noise (action_scale ×
N(0, ``action_noise_std``) per joint, clipped to the control range): how far one control step moves
the ball when only the noise the task already adds changes. A variant is **within tolerance** when
none of its ball position, orientation, angular velocity and region force differences, median and
95th percentile, is larger than that row's; the largest step within tolerance is the one to adopt.

The 2 ms Euler replay of a pair must give back the recorded next state bit for bit (a check that
the replay is the task's physics); the script says so. One-step replays keep the comparison local:
a rollout of many steps diverges for any two steps because the hand and ball are chaotic.

    .tactile/venv/bin/python python_worker/benchmarks/step_replay.py [--num-envs 8] [--steps 60] [--json]
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from typing import Any

import mujoco
import numpy as np

from tactile.shared import quat
from tactile.sim.factory import make_batch_env
from tactile.sim.sensors import read_regions

CONTROL_DT = 0.05
EULER, IMPLICITFAST = mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_IMPLICITFAST
VARIANTS: dict[str, tuple[float, int]] = {
    "1 ms euler (reference)": (0.001, EULER),
    "2 ms euler (default)": (0.002, EULER),
    "2 ms implicitfast": (0.002, IMPLICITFAST),
    "5 ms euler": (0.005, EULER),
    "5 ms implicitfast": (0.005, IMPLICITFAST),
    "10 ms euler": (0.010, EULER),
    "10 ms implicitfast": (0.010, IMPLICITFAST),
}
STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def record(num_envs: int, steps: int, policy: str, std: float, seed: int) -> tuple[Any, list[dict[str, Any]]]:
    """Play the task at 2 ms; the env and the recorded pairs ``{world, model, state, ctrl, xfrc, next}``."""
    env = make_batch_env({"name": "tennis"}, ["all"], 19, num_envs, seed, {})
    rng = np.random.default_rng(seed)
    size = mujoco.mj_stateSize(env.model, STATE)
    prev: list[np.ndarray | None] = [None] * num_envs
    pairs = []
    for _ in range(steps):
        a = np.clip(rng.normal(0.0, std, (num_envs, env.action_dim)), -1, 1) if policy == "random" else np.zeros((num_envs, env.action_dim))
        out = env.step(a)
        done = np.asarray(out.extras["done"])
        for i in range(num_envs):
            m, d = env.world(i)
            now = np.zeros(size)
            mujoco.mj_getState(m, d, now, STATE)
            if prev[i] is not None and not done[i]:
                pairs.append({"world": i, "model": copy.deepcopy(m), "state": prev[i], "ctrl": d.ctrl.copy(), "xfrc": d.xfrc_applied.copy(), "next": now})
            prev[i] = None if done[i] else now
    return env, pairs


def _contacts(m: mujoco.MjModel, d: mujoco.MjData, obj_body: int) -> tuple[float, list[float]]:
    """The deepest penetration of any contact, and the ball's slip speeds against the hand."""
    deepest = max([-float(c.dist) for c in d.contact[: d.ncon]] + [0.0])
    slips = []
    jp1, jp2 = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for c in d.contact[: d.ncon]:
        b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
        if obj_body not in (b1, b2):
            continue
        mujoco.mj_jac(m, d, jp1, None, c.pos, b1)
        mujoco.mj_jac(m, d, jp2, None, c.pos, b2)
        v = (jp1 - jp2) @ d.qvel
        n = c.frame[:3]
        slips.append(float(np.linalg.norm(v - np.dot(v, n) * n)))
    return deepest, slips


def replay(env: Any, pairs: list[dict[str, Any]], dt: float, integrator: int, ctrl_noise: float = 0.0) -> dict[str, Any]:
    """Every pair one control step at ``dt`` with ``integrator`` (the controls perturbed by
    N(0, ``ctrl_noise``) rad per joint when it is positive): the ball's pose, velocity, forces,
    contacts, the CPU time, and the largest difference from the recorded next state."""
    rng = np.random.default_rng(12345)
    q = env.obj_qadr
    body = env.obj_body
    nsub = int(round(CONTROL_DT / dt))
    pos, rot, angvel, force, deep, slip, exact = [], [], [], [], [], [], 0.0
    cpu = 0.0
    for p in pairs:
        m = p["model"]
        m.opt.timestep, m.opt.integrator = dt, integrator
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, p["state"], STATE)
        d.ctrl[:] = p["ctrl"]
        if ctrl_noise > 0:
            lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
            d.ctrl[:] = np.clip(p["ctrl"] + rng.normal(0.0, ctrl_noise, m.nu), lo, hi)
        d.xfrc_applied[:] = p["xfrc"]
        t0 = time.process_time()
        mujoco.mj_step(m, d, nstep=nsub)
        cpu += time.process_time() - t0
        if dt == 0.002 and integrator == EULER:
            now = np.zeros_like(p["next"])
            mujoco.mj_getState(m, d, now, STATE)
            exact = max(exact, float(np.abs(now - p["next"]).max()))
        pos.append(d.qpos[q : q + 3].copy())
        rot.append(d.qpos[q + 3 : q + 7].copy())
        angvel.append(d.qvel[env.obj_dadr + 3 : env.obj_dadr + 6].copy())
        force.append(float(np.linalg.norm(read_regions(m, d, env.layout, "skin")[:, :3], axis=1).sum()))
        dp, sl = _contacts(m, d, body)
        deep.append(dp)
        slip += sl
    return {"pos": np.array(pos), "rot": np.array(rot), "angvel": np.array(angvel), "force": np.array(force), "deep": np.array(deep), "slip": np.array(slip), "cpu": cpu / max(len(pairs), 1), "exact": exact}


NOISE = "1 ms + action noise"
COMPARED = ("pos_mm", "rot_mrad", "angvel", "force")


def within(row: dict[str, Any], noise: dict[str, Any]) -> bool:
    """No compared difference (median, 95th percentile) larger than the action noise's."""
    return all(row[k][s] <= noise[k][s] for k in COMPARED for s in ("median", "p95"))


def largest(rows: dict[str, Any]) -> str:
    """The variant with the largest physics step that is within tolerance."""
    names = list(VARIANTS)
    ok = [n for n, r in rows.items() if n in VARIANTS and r["within_tolerance"]]
    return max(ok, key=lambda n: (VARIANTS[n][0], -names.index(n))) if ok else "none"


def _stat(x: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(x)), "p95": float(np.percentile(x, 95))}


def compare(ref: dict[str, Any], var: dict[str, Any], base_cpu: float) -> dict[str, Any]:
    """The variant against the reference (see the module doc)."""
    return {
        "pos_mm": _stat(np.linalg.norm(var["pos"] - ref["pos"], axis=1) * 1e3),
        "rot_mrad": _stat(np.asarray(quat.angle_between(var["rot"], ref["rot"])) * 1e3),
        "angvel": _stat(np.linalg.norm(var["angvel"] - ref["angvel"], axis=1) / max(float(np.linalg.norm(ref["angvel"], axis=1).mean()), 1e-9)),
        "force": _stat(np.abs(var["force"] - ref["force"]) / max(float(ref["force"].mean()), 1e-9)),
        "penetration_mm": {**_stat(var["deep"] * 1e3), "reference_p95": float(np.percentile(ref["deep"], 95) * 1e3)},
        "slip_mm_s": {"mean": float(var["slip"].mean() * 1e3) if var["slip"].size else 0.0, "reference_mean": float(ref["slip"].mean() * 1e3) if ref["slip"].size else 0.0},
        "cost": var["cpu"] / base_cpu if base_cpu > 0 else float("nan"),
        "cpu_s_per_control_step": var["cpu"],
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--policy", choices=["random", "zero"], default="random")
    p.add_argument("--std", type=float, default=0.37)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    env, pairs = record(args.num_envs, args.steps, args.policy, args.std, args.seed)
    runs = {name: replay(env, pairs, dt, integ) for name, (dt, integ) in VARIANTS.items()}
    noise = env.cfg.action_scale * env.cfg.action_noise_std
    runs[NOISE] = replay(env, pairs, 0.001, EULER, noise)
    ref = runs["1 ms euler (reference)"]
    base = runs["2 ms euler (default)"]["cpu"]
    rows = {name: compare(ref, r, base) for name, r in runs.items()}
    for r in rows.values():
        r["within_tolerance"] = within(r, rows[NOISE])
    exact = runs["2 ms euler (default)"]["exact"]
    if args.json:
        out = {"pairs": len(pairs), "policy": args.policy, "std": args.std, "replay_is_the_task_physics": exact == 0.0, "rows": rows, "largest_step_within_tolerance": largest(rows)}
        print(json.dumps(out, indent=2))
        return 0
    print(f"{len(pairs)} recorded (state, control) pairs, {args.num_envs} worlds, policy {args.policy}" + (f" std {args.std}" if args.policy == "random" else ""))
    print(f"2 ms Euler replay gives back the recorded next state: {'exactly' if exact == 0.0 else f'within {exact:.3g}'}")
    print("against the 1 ms Euler replay of the same pairs, median / 95th percentile after one 50 ms control step:")
    print(f"{'variant':24} {'ball pos mm':>14} {'ball rot mrad':>14} {'ang. vel.':>13} {'region force':>14} {'deepest mm p95':>15} {'slip mm/s':>10} {'cost':>6}  within")
    for name, r in rows.items():
        print(
            f"{name:24} {r['pos_mm']['median']:6.2f} / {r['pos_mm']['p95']:5.2f} {r['rot_mrad']['median']:6.1f} / {r['rot_mrad']['p95']:5.1f}"
            f" {r['angvel']['median']:5.1%} / {r['angvel']['p95']:5.1%} {r['force']['median']:5.1%} / {r['force']['p95']:6.1%}"
            f" {r['penetration_mm']['p95']:15.2f} {r['slip_mm_s']['mean']:10.1f} {r['cost']:6.2f}  {'yes' if r['within_tolerance'] else 'no'}"
        )
    print(f"tolerance: the row '{NOISE}' (one draw of the task's action noise, {noise:.4f} rad per joint); largest step within it: {largest(rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
