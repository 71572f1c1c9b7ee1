"""What each reward pays for dropping, holding and turning (``tactile.sim.incentives``).

Prints the discounted value of the three reference behaviours for the reward forms at the default
scales (the table in docs/environment.md, "What the reward pays for") and for every shipped plan
and object, with whether ``drop < hold < turn``. Pure computation: no physics, same output on every
machine.

    .tactile/venv/bin/python python_worker/benchmarks/incentives.py [--json]
"""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path
from typing import Any

from tactile import _core
from tactile.sim import incentives as I
from tactile.sim.task import TaskConfig

ROOT = Path(__file__).resolve().parents[2]
RUNG1 = {"goal_rotation": "axis", "goal_angle_range": [0.5, 0.7], "success_tolerance": 0.4, "rot_reward_scale": 100.0, "timeout_penalty": 0.0}
FORMS: dict[str, dict[str, Any]] = {
    "linear (the study's printed form), study task": {"rot_reward_form": "linear"},
    "inverse (IGE, the default), study task": {},
    "progress + linear distance, rung 1's goals": {**RUNG1, "rot_reward_form": "progress"},
    "progress + progress distance, rung 1's goals": {**RUNG1, "rot_reward_form": "progress", "dist_reward_form": "progress"},
}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    tennis = json.loads(_core.object_spec_json("tennis"))["hold_region"]
    forms = {name: I.values(TaskConfig.from_overrides(t), 0.998, True, tennis).as_dict() for name, t in FORMS.items()}
    plans: dict[str, dict[str, float]] = {}
    for plan in sorted((ROOT / "sweeps").rglob("*.toml")):
        doc = tomllib.loads(plan.read_text())
        for obj in doc.get("object", [{"name": "tennis"}]):
            region = json.loads(_core.object_spec_json(obj["name"]))["hold_region"]
            v = I.plan_values(doc.get("task", {}), doc.get("learner", {}), region)
            plans[f"{plan.relative_to(ROOT).as_posix()} ({obj['name']})"] = {**v.as_dict(), "ordered": float(v.ordered())}
    if args.json:
        print(json.dumps({"forms": forms, "plans": plans}, indent=2))
        return 0
    print(f"{'reward (tennis, gamma 0.998, time-outs bootstrapped)':56} {'drop':>8} {'hold':>9} {'turn':>8}")
    for name, v in forms.items():
        print(f"{name:56} {v['drop']:8.1f} {v['hold']:9.1f} {v['turn']:8.1f}")
    print()
    print(f"{'plan (object)':56} {'drop':>8} {'hold':>9} {'turn':>8}  drop < hold < turn")
    for name, v in plans.items():
        print(f"{name:56} {v['drop']:8.1f} {v['hold']:9.1f} {v['turn']:8.1f}  {'yes' if v['ordered'] else 'NO'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
