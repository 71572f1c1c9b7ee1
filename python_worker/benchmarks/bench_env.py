"""Throughput of the batched tactile env against a raw ``mj_step`` loop and Gymnasium-Robotics.

Prints env steps per second per core (per process-CPU-second, robust on a shared machine; wall
figures too) for:
  (a) raw: the physics alone of run (b): every ``mj_step(m, d, nstep=25)`` call that (b) made,
      replayed from the same state (``mj_setState`` + ``mj_step``) on the same models;
  (b) ours: ``TactileBatchEnv.step`` with all 19 regions, default task (randomisation on,
      auto-resets included), random actions;
  (c) gym: ``gymnasium.make("HandManipulateEgg-v1")`` ``env.step`` (n_substeps 20) with random
      actions, resets included;
  (d) raw_egg: the physics alone of run (c), replayed the same way.
The replays are recorded in an untimed pass (``mujoco.mj_step`` wrapped), so (a) and (b), and
(c) and (d), simulate the same states. Variants are interleaved; each figure is the best of
``--repeats`` runs. Ratios b/a and c/d.

    python benchmarks/bench_env.py [--num-envs 16] [--steps 100] [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable

import mujoco
import numpy as np

SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


def _timed(fn: Callable[[], None], n_env_steps: int) -> tuple[float, float]:
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    w1, c1 = time.perf_counter(), time.process_time()
    return n_env_steps / max(c1 - c0, 1e-9), n_env_steps / max(w1 - w0, 1e-9)


def _record(fn: Callable[[], None]) -> list[tuple[mujoco.MjModel, mujoco.MjData, np.ndarray, int]]:
    """Run ``fn`` with ``mujoco.mj_step`` wrapped; return every call's (model, data, state, nstep)."""
    orig = mujoco.mj_step
    calls: list[tuple[mujoco.MjModel, mujoco.MjData, np.ndarray, int]] = []

    def wrapped(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        st = np.empty(mujoco.mj_stateSize(m, SPEC))
        mujoco.mj_getState(m, d, st, SPEC)
        calls.append((m, d, st, nstep))
        orig(m, d, nstep=nstep)

    mujoco.mj_step = wrapped
    try:
        fn()
    finally:
        mujoco.mj_step = orig
    return calls


def _replay(calls: list[tuple[mujoco.MjModel, mujoco.MjData, np.ndarray, int]]) -> Callable[[], None]:
    def run() -> None:
        step, set_state = mujoco.mj_step, mujoco.mj_setState
        for m, d, st, k in calls:
            set_state(m, d, st, SPEC)
            step(m, d, nstep=k)

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=100, help="batched steps per measurement")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--action-scale", type=float, default=0.5, help="random actions U(-s, s)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import gymnasium
    import gymnasium_robotics

    from tactile.sim.env import make_batch_env

    gymnasium.register_envs(gymnasium_robotics)
    n, steps, s = args.num_envs, args.steps, args.action_scale
    rng = np.random.default_rng(0)
    acts = rng.uniform(-s, s, (steps, n, 20))
    env = make_batch_env({"name": "tennis"}, ["all"], 19, n, 0, {})
    resets = [0]

    def run_ours() -> None:
        env.reset(0)
        resets[0] = 0
        for a in acts:
            r = env.step(a)
            resets[0] += int(np.sum(r.terminated | r.truncated))

    gym_env = gymnasium.make("HandManipulateEgg-v1")
    gym_acts = rng.uniform(-s, s, (steps * n, 20)).astype(np.float32)

    def run_gym() -> None:
        gym_env.reset(seed=0)
        for a in gym_acts:
            _, _, term, trunc, _ = gym_env.step(a)
            if term or trunc:
                gym_env.reset()

    raw = _replay(_record(run_ours))
    raw_egg = _replay(_record(run_gym))
    variants = {"raw": raw, "ours": run_ours, "gym": run_gym, "raw_egg": raw_egg}
    best = {name: [0.0, 0.0] for name in variants}
    for _ in range(args.repeats):
        for name, fn in variants.items():
            cpu, wall = _timed(fn, steps * n)
            best[name][0] = max(best[name][0], cpu)
            best[name][1] = max(best[name][1], wall)
    out = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "mujoco": mujoco.__version__,
        "num_envs": n,
        "env_steps_per_measurement": steps * n,
        "auto_resets_in_ours": resets[0],
        "substeps_ours": env.substeps,
        "substeps_gym": gym_env.unwrapped.n_substeps,
        "repeats": args.repeats,
        "env_steps_per_cpu_s": {name: round(v[0], 1) for name, v in best.items()},
        "env_steps_per_wall_s": {name: round(v[1], 1) for name, v in best.items()},
        "ratio_ours_vs_raw_cpu": round(best["ours"][0] / best["raw"][0], 3),
        "ratio_gym_vs_raw_egg_cpu": round(best["gym"][0] / best["raw_egg"][0], 3),
        "ratio_ours_vs_raw_wall": round(best["ours"][1] / best["raw"][1], 3),
        "ratio_gym_vs_raw_egg_wall": round(best["gym"][1] / best["raw_egg"][1], 3),
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"mujoco {out['mujoco']}, {n} envs, {steps * n} env steps per measurement, best of {args.repeats}")
    print(f"{'variant':10s} {'steps/cpu-s':>12s} {'steps/wall-s':>13s}")
    for name in variants:
        print(f"{name:10s} {best[name][0]:12.1f} {best[name][1]:13.1f}")
    print(f"ours / raw (k={out['substeps_ours']}):     {out['ratio_ours_vs_raw_cpu']:.3f} (cpu)  {out['ratio_ours_vs_raw_wall']:.3f} (wall)")
    print(f"gym / raw egg (k={out['substeps_gym']}): {out['ratio_gym_vs_raw_egg_cpu']:.3f} (cpu)  {out['ratio_gym_vs_raw_egg_wall']:.3f} (wall)")
    print(f"auto-resets in one run of ours: {resets[0]}")


if __name__ == "__main__":
    main()
