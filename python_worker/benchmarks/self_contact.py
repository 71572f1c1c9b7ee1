"""How much of what the skin feels is the object: the self-contact share of the region forces.

With ``task.touch = "skin"`` a region reports every contact on its link's palmar half, finger on
finger and finger on palm included. This script plays the env with all 19 regions under a policy
(``zero``: hold still; ``random``: Gaussian actions of the given std, an exploring policy) and, at
every step, reads each region both ways (``skin`` and ``object``: the link's own contacts with the
object, from MuJoCo's contact list) in the same state. It prints, per region and summed over the
hand, the share of the skin's force magnitude that comes from the object.

    .tactile/venv/bin/python python_worker/benchmarks/self_contact.py [--object tennis] [--std 0.37]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from tactile.shared import core
from tactile.sim.factory import make_batch_env
from tactile.sim.sensors import read_regions


def measure(object_name: str, policy: str, std: float, num_envs: int, steps: int, seed: int) -> dict[str, object]:
    env = make_batch_env({"name": object_name}, ["all"], core.NUM_REGIONS, num_envs, seed, {"touch": "skin"})
    rng = np.random.default_rng(seed)
    skin = np.zeros(core.NUM_REGIONS)
    obj = np.zeros(core.NUM_REGIONS)
    for _ in range(steps):
        a = np.clip(rng.normal(0.0, std, (num_envs, env.action_dim)), -1, 1) if policy == "random" else np.zeros((num_envs, env.action_dim))
        env.step(a)
        for i in range(num_envs):
            m, d = env.world(i)
            skin += np.linalg.norm(read_regions(m, d, env.layout, "skin")[:, :3], axis=1)
            obj += np.linalg.norm(read_regions(m, d, env.layout, "object")[:, :3], axis=1)
    names = core.region_names()
    return {
        "object": object_name,
        "policy": policy if policy == "zero" else f"random std {std}",
        "env_steps": steps * num_envs,
        "object_share_of_skin_force": float(obj.sum() / skin.sum()) if skin.sum() > 0 else None,
        "per_region": {n: (float(o / s) if s > 0 else None) for n, o, s in zip(names, obj, skin)},
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--object", default="tennis")
    p.add_argument("--std", type=float, default=0.37, help="std of the random policy's actions (0.37 = exp(-1), the easy rungs' initial policy)")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    for policy in ("zero", "random"):
        r = measure(a.object, policy, a.std, a.num_envs, a.steps, a.seed)
        if a.json:
            print(json.dumps(r))
            continue
        print(f"{r['object']}, {r['policy']}, {r['env_steps']} env steps: the object is {r['object_share_of_skin_force']:.0%} of the skin's force")
        per = r["per_region"]
        assert isinstance(per, dict)
        print("  " + "  ".join(f"{n} {v:.0%}" if v is not None else f"{n} -" for n, v in per.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
