"""The negative controls a learning curve is set beside: what a policy that does not learn scores on
the same task, the same envs and the same seed of the environments."""

from __future__ import annotations

from typing import Any

import numpy as np

from tactile.sim.factory import make_batch_env

ENV_SEED = 10_007
"""The environments' seed of every control, so that two controls of one spec see the same episodes."""


def control(spec: dict[str, Any], policy: str, std: float, steps: int) -> tuple[float, float]:
    """Mean successes per finished episode of ``policy`` (``zero``: the hand held still; ``random``:
    Gaussian actions of std ``std``, the untrained policy's exploration) over ``steps`` steps of the
    spec's task at its ``num_envs``, and the share of those episodes that ended in a drop (both NaN
    when no episode finished)."""
    if policy not in ("zero", "random"):
        raise ValueError(f"control policy `{policy}`: expected `zero` or `random`")
    n = int(spec["budget"]["num_envs"])
    env = make_batch_env(spec["object"], list(spec["config"]["regions"]), int(spec["tactile_slots"]), n, ENV_SEED, spec["task"])
    rng = np.random.default_rng(0)
    succ: list[int] = []
    drops: list[bool] = []
    for _ in range(steps):
        a = np.clip(rng.normal(0.0, std, (n, env.action_dim)), -1, 1) if policy == "random" else np.zeros((n, env.action_dim))
        r = env.step(a)
        done = r.terminated | r.truncated
        succ += [int(s) for s in r.successes[done]]
        drops += [bool(x) for x in r.dropped[done]]
    return (float(np.mean(succ)), float(np.mean(drops))) if succ else (float("nan"), float("nan"))
