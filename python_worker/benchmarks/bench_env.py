"""Env throughput against the physics it runs, and memory per env (run by ``tactile bench env``).

Throughput, in env steps per process-CPU-second (per core), each variant timed ``--repeats``
times, interleaved, from the same start state:

- ``raw``: the env's own worlds (model with their parameters, data) stepped continuously with
  ``mj_step(m, d, nstep)``, with the controls and the substeps the env used (recorded per ``mj_step`` call in an untimed pass of
  ``ours``), in the same order, and nothing else: no task logic, sensor read-out, resets or
  replayed states. The physics alone, so ``ours / raw`` is at most 1 up to noise.
- ``ours``: ``TactileBatchEnv.step`` with all 19 regions and the default task (randomisation and
  auto-resets on), random actions.
- ``gym`` and ``gym_raw``: Gymnasium-Robotics' ``HandManipulateEgg-v1`` ``env.step`` with random
  actions (resets included), and its model stepped the same way as ``raw``.

Memory: resident bytes per added env at ``--memory-envs`` envs, from two fresh processes that
build and step an env of N and of N/2 envs: (RSS(N) - RSS(N/2)) / (N/2).

Prints one JSON object (see docs/benchmarks.md)::

    python benchmarks/bench_env.py [--num-envs 16] [--steps 100] [--repeats 5] [--memory-envs 256] [--quick]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from common import emit, log, spread

Call = tuple[int, np.ndarray, int]
"""One ``mj_step`` call of a pass: the index of its data, the controls it stepped with, nstep."""


def record_calls(fn: Callable[[], None], datas: list[mujoco.MjData]) -> list[Call]:
    """Run ``fn`` with ``mujoco.mj_step`` wrapped; return every call on one of ``datas``."""
    index = {id(d): i for i, d in enumerate(datas)}
    orig = mujoco.mj_step
    calls: list[Call] = []

    def wrapped(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        if id(d) in index:
            calls.append((index[id(d)], d.ctrl.copy(), nstep))
        orig(m, d, nstep=nstep)

    mujoco.mj_step = wrapped
    try:
        fn()
    finally:
        mujoco.mj_step = orig
    return calls


World = Callable[[int], tuple[mujoco.MjModel, mujoco.MjData]]
"""World ``i``'s model (holding its parameters) and data."""


def worlds_of(env: Any) -> World:
    """The env's worlds, through its ``world(i)`` (the worlds share one model: it loads world ``i``'s
    parameters into it)."""
    world: World = env.world
    return world


def stepping(world: World, calls: list[Call]) -> Callable[[], None]:
    """The raw baseline of ``calls``: the same worlds, controls and substeps, stepped continuously."""

    def run() -> None:
        step = mujoco.mj_step
        for i, ctrl, nstep in calls:
            m, d = world(i)
            d.ctrl[:] = ctrl
            step(m, d, nstep=nstep)

    return run


def rss_bytes() -> int:
    """This process's resident set size."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def rss_with_envs(n: int) -> int:
    """The RSS of this process after building an env of ``n`` envs and stepping it."""
    from tactile.sim.factory import make_batch_env

    env = make_batch_env({"name": "tennis"}, ["all"], 19, n, 0, {})
    for _ in range(3):
        env.step(np.zeros((n, env.action_dim)))
    return rss_bytes()


def memory_per_env(n: int) -> dict[str, Any]:
    """Resident bytes per added env around ``n`` envs, each count in a fresh process."""
    half = max(1, n // 2)
    rss = {}
    for k in (half, n):
        out = subprocess.run([sys.executable, __file__, "--rss-of", str(k)], check=True, capture_output=True, text=True)
        rss[k] = int(out.stdout.strip().splitlines()[-1])
    return {"at_envs": n, "bytes_per_env": round((rss[n] - rss[half]) / (n - half)) if n > half else None, "rss_bytes": {str(k): v for k, v in rss.items()}}


def throughput(variants: dict[str, tuple[Callable[[], None], Callable[[], None]]], env_steps: int, repeats: int) -> dict[str, list[float]]:
    """Env steps per CPU-second of each variant (``(reset, run)``: only ``run`` is timed), per repeat."""
    out: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(repeats):
        for name, (reset, run) in variants.items():
            reset()
            c0 = time.process_time()
            run()
            out[name].append(env_steps / max(time.process_time() - c0, 1e-9))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=100, help="batched steps per measurement")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--memory-envs", type=int, default=256, help="envs at which memory per env is measured")
    ap.add_argument("--action-scale", type=float, default=0.5, help="random actions U(-s, s)")
    ap.add_argument("--quick", action="store_true", help="tiny sizes (a check that it runs, not a measurement)")
    ap.add_argument("--rss-of", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.rss_of:
        print(rss_with_envs(args.rss_of))
        return 0
    if args.quick:
        args.num_envs, args.steps, args.repeats, args.memory_envs = 2, 5, 2, 4

    import gymnasium
    import gymnasium_robotics

    from tactile.sim.factory import make_batch_env

    gymnasium.register_envs(gymnasium_robotics)
    n, steps, s = args.num_envs, args.steps, args.action_scale
    rng = np.random.default_rng(0)
    acts = rng.uniform(-s, s, (steps, n, 20))
    log(f"env: {n} envs x {steps} steps, {args.repeats} repeats")
    env = make_batch_env({"name": "tennis"}, ["all"], 19, n, 0, {})
    resets = [0]

    def reset_ours() -> None:
        env.reset(0)

    def run_ours() -> None:
        for a in acts:
            r = env.step(a)
            resets[0] += int(np.sum(r.terminated | r.truncated))

    gym_env = gymnasium.make("HandManipulateEgg-v1")
    gym = gym_env.unwrapped
    gym_acts = rng.uniform(-s, s, (steps * n, 20)).astype(np.float32)

    def reset_gym() -> None:
        gym_env.reset(seed=0)

    def run_gym() -> None:
        for a in gym_acts:
            _, _, term, trunc, _ = gym_env.step(a)
            if term or trunc:
                gym_env.reset()

    reset_ours()
    raw = stepping(worlds_of(env), record_calls(run_ours, env.physics.datas))
    reset_gym()
    gym_raw = stepping(lambda _: (gym.model, gym.data), record_calls(run_gym, [gym.data]))
    resets[0] = 0
    variants = {"raw": (reset_ours, raw), "ours": (reset_ours, run_ours), "gym": (reset_gym, run_gym), "gym_raw": (reset_gym, gym_raw)}
    per_repeat = throughput(variants, steps * n, args.repeats)
    ratio = [o / r for o, r in zip(per_repeat["ours"], per_repeat["raw"], strict=True)]
    gym_ratio = [g / r for g, r in zip(per_repeat["gym"], per_repeat["gym_raw"], strict=True)]
    log(f"env: memory at {args.memory_envs} envs")
    emit(
        {
            "num_envs": n,
            "steps": steps,
            "repeats": args.repeats,
            "substeps": env.substeps,
            "gym_substeps": gym.n_substeps,
            "auto_resets_per_repeat": resets[0] / args.repeats,
            "steps_per_s_per_core": {name: spread(v, 1) for name, v in per_repeat.items()},
            "ratio_to_raw": spread(ratio),
            "gym_ratio_to_raw": spread(gym_ratio),
            "memory": memory_per_env(args.memory_envs),
        }
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
