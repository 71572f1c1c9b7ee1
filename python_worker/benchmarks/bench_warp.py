"""The MuJoCo Warp backend against the CPU backend, in one invocation (run by ``tactile bench warp``).

Every figure is wall-clock env steps per second of one process, with ratios against the CPU
backend (``TactileBatchEnv``, MuJoCo's C engine, one core) measured in the same invocation:

- ``cpu``: the CPU backend at ``--cpu-envs`` envs, random actions, all 19 regions.
- ``warp_rows``, one per ``--worlds`` N: ``TactileBatchEnv`` on ``WarpPhysics`` on ``--device`` with N worlds, the same
  task and actions; ``physics_steps_per_s`` times the device physics alone (``substeps`` calls
  of ``mujoco_warp.step`` per env step, no task logic, no host copies), ``sensors_off`` the same
  env with MuJoCo's sensor stage disabled (what the 19 contact sensors cost); ``task_steps_per_s``
  times the task logic alone on the device (torch: actions, noise, wrenches, rewards, observations,
  the critic's state, no physics), ``host_task_steps_per_s`` the same logic in numpy on the host at
  the same N (what the task costs when the state comes to the host each step).
- ``parity``: one physics step from three recorded states (rest, grasp, finger on finger) on
  the device against the C engine (``tactile.sim.warp_check.one_step``).
- ``train``: the worker's training loop (rl_games, the study's network, ``bench_train.SIZES["study"]``)
  on the warp backend at the largest N, and
  on the CPU backend at ``--cpu-envs``, as ``bench_train.py`` measures it.

The first steps of each size are left out (kernel compilation, graph capture). On Warp's CPU
device (no GPU) the kernels run on one core with generic code: the figures there say only that
the backend works, not how fast a GPU is. Prints one JSON object (see docs/benchmarks.md)::

    python benchmarks/bench_warp.py [--device cuda] [--worlds 1024,4096,8192] [--steps 20] [--quick]
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from typing import Any

import numpy as np

from common import emit, log, spread


def _actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, (n, 20)).astype(np.float32)


def time_env(env: Any, steps: int, warmup: int, repeats: int, seed: int) -> dict[str, Any]:
    """Env steps per second of ``env.step`` with random actions (after ``warmup`` untimed steps)."""
    rng = np.random.default_rng(seed)
    env.reset(seed)
    for _ in range(warmup):
        env.step(_actions(rng, env.num_envs))
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(_actions(rng, env.num_envs))
        rates.append(env.num_envs * steps / (time.perf_counter() - t0))
    return spread(rates, 1)


def time_physics(env: Any, steps: int, repeats: int) -> dict[str, Any]:
    """Env steps per second of the device physics alone: ``substeps`` MuJoCo Warp steps per env step."""
    wp = env.physics.wp
    rates = []
    for _ in range(repeats):
        wp.synchronize_device(env.physics.device)
        t0 = time.perf_counter()
        with wp.ScopedDevice(env.physics.device):
            for _ in range(steps):
                env.physics.step_all()
        wp.synchronize_device(env.physics.device)
        rates.append(env.num_envs * steps / (time.perf_counter() - t0))
    return spread(rates, 1)


def time_task(env: Any, steps: int, repeats: int, seed: int) -> dict[str, Any]:
    """Env steps per second of the task logic alone: ``env.step`` with its physics left out (actions,
    noise, region wrenches from the physics arrays, rewards, terminations, observations) plus the
    critic's state; the physics does not move, so nothing resets. In the env's namespace (numpy on
    the CPU backend, torch on the Warp device)."""
    from tactile.shared.xp import to_host
    from tactile.sim.physics import ALL

    rng = np.random.default_rng(seed)
    actions = [_actions(rng, env.num_envs) for _ in range(4)]

    def no_physics() -> None:
        env.wrench = env._read_wrench(ALL)

    def one(k: int) -> None:
        r = env.step(actions[k % 4])
        env.privileged_state()
        to_host(r.reward[:1])  # waits for the device

    env.reset(seed)
    env._simulate = no_physics  # this instance only
    try:
        one(0)
        rates = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for k in range(steps):
                one(k)
            rates.append(env.num_envs * steps / (time.perf_counter() - t0))
    finally:
        del env._simulate
    return spread(rates, 1)


def time_resets(env: Any, repeats: int) -> float:
    """Milliseconds per world of starting new episodes in ``min(64, N)`` worlds at once (the draws,
    ``mj_setConst`` of each, the writes, and the physics reset and forward pass), median of ``repeats``."""
    from tactile.shared.xp import to_host

    idx = np.arange(min(64, env.num_envs))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        env._reset_many(idx)
        env._finish_resets(idx)
        to_host(env.physics.qpos[:1])  # waits for the device
        times.append((time.perf_counter() - t0) / len(idx) * 1e3)
    return round(float(np.median(times)), 3)


def task_row(n: int, device: str, steps: int, repeats: int, env: Any = None) -> dict[str, Any]:
    """The task logic at ``n`` worlds on the device (``env``, or a new warp env) and in numpy on the host."""
    from tactile.sim.factory import make_batch_env

    env = env if env is not None else warp_env(n, device, sensors=True)
    on_device = time_task(env, steps, repeats, 1)
    reset_device = time_resets(env, repeats)
    log(f"warp: the same task logic in numpy on the host, {n} envs")
    host = make_batch_env({"name": "tennis"}, ["all"], 19, n, 0)
    on_host = time_task(host, steps, repeats, 1)
    reset_host = time_resets(host, repeats)
    return {
        "worlds": n,
        "task_steps_per_s": on_device,
        "host_task_steps_per_s": on_host,
        "task_on_device_ratio": round(on_device["median"] / on_host["median"], 3),
        "reset_ms_per_world": reset_device,
        "host_reset_ms_per_world": reset_host,
    }


def warp_env(n: int, device: str, sensors: bool) -> Any:
    from tactile.sim.factory import make_batch_env

    env = make_batch_env({"name": "tennis"}, ["all"], 19, n, 0, {"physics": "warp", "device": device})
    if not sensors:
        from mujoco_warp._src.types import DisableBit

        wm = env.physics.wm  # type: ignore[attr-defined]
        wm.opt.disableflags = int(wm.opt.disableflags) | int(DisableBit.SENSOR)
    return env


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", choices=["cpu", "cuda"], default=None, help="default: cuda when Warp sees a GPU, else cpu")
    p.add_argument("--worlds", default=None, help="comma-separated world counts (default: 1024,4096,8192 on cuda, 16,64 on cpu)")
    p.add_argument("--cpu-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=20, help="env steps per timing")
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--train-epochs", type=int, default=4, help="training epochs per backend, the first left out (0: no training figure)")
    p.add_argument("--horizon", type=int, default=16)
    p.add_argument("--quick", action="store_true", help="tiny sizes (a check that it runs, not a measurement)")
    p.add_argument("--task-only", action="store_true", help="only the task logic, device against host, at each --worlds (no physics timing, parity or training)")
    a = p.parse_args()

    from tactile.sim.factory import make_batch_env
    from tactile.sim.physics_warp import warp_device, warp_summary

    summary = warp_summary()
    device = a.device or ("cuda" if any(d["name"].startswith("cuda") for d in summary["devices"]) else "cpu")
    dev = warp_device(device)
    worlds = [int(w) for w in (a.worlds or ("1024,4096,8192" if device == "cuda" else "16,64")).split(",")]
    import torch

    torch.set_num_threads(1)  # one core for each side, as bench_train measures the learner
    if a.quick:
        worlds, a.cpu_envs, a.steps, a.warmup, a.repeats, a.train_epochs, a.horizon = [4], 4, 2, 1, 1, 2, 4
    figures: dict[str, Any] = {"device": str(dev), "device_name": dev.name, **{k: summary[k] for k in ("warp", "mujoco_warp", "cuda_driver")}}
    figures["steps"] = a.steps
    if a.task_only:
        figures["task_rows"] = [task_row(n, device, a.steps, a.repeats) for n in worlds]
        emit(figures)
        return 0

    from tactile.sim.warp_check import one_step, recorded_states

    log("warp: one step from recorded states against the C engine")
    figures["parity"] = {name: one_step(m, d, device) for name, (m, d) in recorded_states().items()}
    log(f"warp: CPU backend, {a.cpu_envs} envs")
    cpu = make_batch_env({"name": "tennis"}, ["all"], 19, a.cpu_envs, 0)
    figures["substeps"] = cpu.substeps
    figures["cpu"] = {"num_envs": a.cpu_envs, "env_steps_per_s": time_env(cpu, a.steps, a.warmup, a.repeats, 1)}
    base = figures["cpu"]["env_steps_per_s"]["median"]
    rows = []
    for n in worlds:
        log(f"warp: {n} worlds on {dev} (sensors on, then off)")
        t0 = time.perf_counter()
        env = warp_env(n, device, sensors=True)
        built = time.perf_counter() - t0
        on = time_env(env, a.steps, a.warmup, a.repeats, 1)
        physics = time_physics(env, a.steps, a.repeats)
        task = task_row(n, device, a.steps, a.repeats, env)
        off_env = warp_env(n, device, sensors=False)
        off = time_env(off_env, a.steps, a.warmup, a.repeats, 1)
        rows.append({
            "worlds": n,
            "build_s": round(built, 1),
            "env_steps_per_s": on,
            "physics_steps_per_s": physics,
            "sensors_off_env_steps_per_s": off,
            "ratio_to_cpu": round(on["median"] / base, 3),
            "sensor_cost": round(1.0 - on["median"] / off["median"], 3),
            "task_share": round(1.0 - on["median"] / physics["median"], 3),
            **{k: v for k, v in task.items() if k != "worlds"},
        })
        del env, off_env
    figures["warp_rows"] = rows

    if a.train_epochs > 0:
        import bench_train

        dense, lstm = bench_train.SIZES["study"]
        n = worlds[-1]
        out: dict[str, Any] = {"dense_units": dense, "lstm_units": lstm, "horizon": a.horizon}
        with contextlib.redirect_stdout(sys.stderr):
            log(f"warp: training on warp at {n} worlds (dense {dense}, LSTM {lstm})")
            out["warp"] = bench_train.measure(n, a.horizon, a.train_epochs, 1, dense, lstm, 0, task={"physics": "warp", "device": device})
            log(f"warp: training on the CPU backend at {a.cpu_envs} envs")
            out["cpu"] = bench_train.measure(a.cpu_envs, a.horizon, a.train_epochs, 1, dense, lstm, 0, task={})
        out["ratio_to_cpu"] = round(out["warp"]["train_steps_per_s"] / out["cpu"]["train_steps_per_s"], 3)
        figures["train"] = out
    emit(figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
