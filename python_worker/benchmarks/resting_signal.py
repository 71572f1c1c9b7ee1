"""The tactile signal against the tactile noise and the observation clip, per catalog object.

For every object of the catalog this plays the task with all 19 regions and the tactile noise off,
and reads the region forces (``task.touch``, default ``skin``) that the policy would see:

- at rest: zero actions, after 20 steps (1 s: the ball has landed), the force magnitude of every
  region in contact (above 1 mN); printed as the median and the 25th percentile, beside the noise's
  own magnitude (the norm of three components of std ``tactile_noise_force``: about 1.6 std);
- under exploration: Gaussian actions of std ``--std`` (1 = the study's initial policy), the 99.9th
  percentile and the largest region force, beside the observation's clip in newtons
  (``clip_obs / tactile_force_scale``).

    .tactile/venv/bin/python python_worker/benchmarks/resting_signal.py [--num-envs 16] [--steps 100] [--json]
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from tactile import _core
from tactile.shared import core
from tactile.sim.factory import make_batch_env
from tactile.sim.task import TaskConfig


def forces(object_name: str, policy_std: float, num_envs: int, steps: int, seed: int, task: dict[str, Any]) -> np.ndarray:
    """Region force magnitudes ``[steps - 20, N, 19]`` from step 20 on, tactile noise off."""
    env = make_batch_env({"name": object_name}, ["all"], core.NUM_REGIONS, num_envs, seed, {**task, "tactile_noise_force": 0.0, "tactile_noise_torque": 0.0})
    rng = np.random.default_rng(seed)
    out = []
    for t in range(steps):
        a = np.clip(rng.normal(0.0, policy_std, (num_envs, env.action_dim)), -1, 1) if policy_std > 0 else np.zeros((num_envs, env.action_dim))
        env.step(a)
        if t >= 20:
            out.append(np.linalg.norm(np.asarray(env.wrench)[:, :, :3], axis=-1))
    return np.array(out)


def measure(object_name: str, std: float, num_envs: int, steps: int, seed: int, task: dict[str, Any]) -> dict[str, float]:
    cfg = TaskConfig.from_overrides(task)
    rest = forces(object_name, 0.0, num_envs, steps, seed, task)
    touching = rest[rest > 1e-3]
    explore = forces(object_name, std, num_envs, steps, seed, task)
    noise = float(np.mean(np.linalg.norm(np.random.default_rng(0).normal(0.0, cfg.tactile_noise_force, (20000, 3)), axis=1)))
    return {
        "rest_median_n": float(np.median(touching)) if touching.size else 0.0,
        "rest_p25_n": float(np.percentile(touching, 25)) if touching.size else 0.0,
        "noise_magnitude_n": noise,
        "rest_above_noise_share": float(np.mean(touching > noise)) if touching.size else 0.0,
        "explore_p999_n": float(np.percentile(explore, 99.9)),
        "explore_max_n": float(explore.max()),
        "clip_n": float(cfg.clip_obs / cfg.tactile_force_scale) if cfg.clip_obs > 0 else float("inf"),
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--std", type=float, default=1.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--objects", default="", help="comma-separated names (default: the whole catalog)")
    p.add_argument("--task", default="{}", help="task overrides as JSON")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    task = json.loads(args.task)
    names = [n for n in args.objects.split(",") if n] or [o["name"] for o in json.loads(_core.objects_json())]
    rows = {n: measure(n, args.std, args.num_envs, args.steps, args.seed, task) for n in names}
    if args.json:
        print(json.dumps({"task": task, "std": args.std, "rows": rows}, indent=2))
        return 0
    print(f"region forces, {args.num_envs} worlds x {args.steps} steps; exploration std {args.std}; task overrides {task}")
    print(f"{'object':10} {'rest median':>12} {'rest p25':>9} {'noise':>8} {'above noise':>12} {'explore p99.9':>14} {'max':>8} {'clip':>7}")
    for n, r in rows.items():
        print(
            f"{n:10} {r['rest_median_n']:10.3f} N {r['rest_p25_n']:7.3f} N {r['noise_magnitude_n']:6.3f} N {r['rest_above_noise_share']:11.0%}"
            f" {r['explore_p999_n']:12.2f} N {r['explore_max_n']:6.1f} N {r['clip_n']:5.1f} N"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
