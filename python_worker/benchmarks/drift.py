"""What the action noise does to a hand that is told to hold still.

Plays the task with zero actions for ``--steps`` control steps (150 by default: 7.5 s, inside the
8 s goal timeout, so no episode is truncated) under each ``task.action_noise_mode`` and with the
action noise off, and prints per setting: the share of balls that fell (episodes ended by a drop),
how far the commanded joint targets moved from their start (rms over joints and worlds), the share
of targets at a joint limit at the end, and how far the fingertips moved (the largest of the five
per world, from where they were after ``--settle`` steps, 1 s, when the ball has landed and the
hand has taken its load; mean and largest over the worlds that kept their ball; the first second's
settling is printed beside it). Every other task setting is the default (the study's task) unless ``--task`` changes it.

    .tactile/venv/bin/python python_worker/benchmarks/drift.py [--object tennis] [--num-envs 64] [--json]
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from tactile.sim.incentives import zero_action_drift

SETTINGS: dict[str, dict[str, Any]] = {
    "noise at the targets (default)": {"action_noise_mode": "target"},
    "noise integrated": {"action_noise_mode": "integrated"},
    "no action noise": {"action_noise": False},
}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--object", default="tennis")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=150)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--settle", type=int, default=20, help="steps before fingertip motion is counted")
    p.add_argument("--task", default="{}", help="task overrides as JSON, applied to every setting")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    base = json.loads(args.task)
    rows = {name: zero_action_drift(args.object, {**base, **extra}, args.num_envs, args.steps, args.seed, args.settle) for name, extra in SETTINGS.items()}
    if args.json:
        print(json.dumps({"object": args.object, "steps": args.steps, "task": base, "rows": rows}, indent=2))
        return 0
    print(f"{args.object}, {args.num_envs} worlds, {args.steps} zero-action steps, task overrides {base}")
    print(f"fingertip motion from step {args.settle} on; 'settle' = their motion in the steps before")
    print(f"{'setting':32} {'fell':>6} {'target rms':>11} {'at limit':>9} {'tips mean':>10} {'tips max':>9} {'settle':>8}")
    for name, r in rows.items():
        print(
            f"{name:32} {r['dropped_share']:6.1%} {r['target_drift_rms_rad']:9.3f} rad {r['targets_at_limit_share']:9.1%}"
            f" {r['fingertip_moved_mean_mm']:7.1f} mm {r['fingertip_moved_max_mm']:6.1f} mm {r['fingertip_settle_mean_mm']:5.1f} mm"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
