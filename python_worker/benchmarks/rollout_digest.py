"""One SHA-256 over seeded CPU rollouts of the batched environment, for checking that a change to
the environment's code keeps the physics and the task bit-identical.

For each variant of the task (the default, averaged touch, the object's own sensors, the host
contact list, strong pushes, study_joints with a near goal, an axis goal with the tip sites) the
CPU environment (``task.physics = "mujoco"``) is built with ``--envs`` worlds, seeded, and stepped
``--steps`` times under seeded random actions, with short goal timeouts (auto-resets), an explicit
re-seeded reset half-way, and a checkpoint round trip (``get_state`` into a fresh batch, which then
takes the steps) at three quarters. Every observation, reward, termination, truncation, critic state
and region wrench goes into the digest, with the checkpoint's contents and the recorder's frame
(the keys it had before the sensed readings: ``region_sensed`` is a copy of what the observation's
tactile slots hold before their scales, so the observations cover it). Prints
``{"digest": ..., "variants": {name: digest}}`` as one JSON line.

    python benchmarks/rollout_digest.py [--steps 200] [--envs 3]
"""

from __future__ import annotations

import argparse
import hashlib
import json
from typing import Any

import numpy as np

from tactile.shared.xp import to_host
from tactile.sim.factory import make_batch_env

SHORT = {"goal_timeout_s": 0.5, "max_consecutive_successes": 2}
VARIANTS: dict[str, dict[str, Any]] = {
    "default": {},
    "tactile_average": {**SHORT, "tactile_average": True},
    "object_native": {**SHORT, "touch": "object_native"},
    "object": {**SHORT, "touch": "object"},
    "pushes": {**SHORT, "force_prob_range": [0.5, 0.9], "force_scale": 5.0},
    "joints_near": {**SHORT, "obs_space": "study_joints", "goal_rotation": "near", "action_noise_mode": "integrated"},
    "axis_tips": {**SHORT, "goal_rotation": "axis", "position_points": "tip_sites", "obs_space": "openai"},
}
# Frame keys added with the recorded sensed readings, left out so the digest stays comparable.
SENSED_FRAME_KEYS = ("region_sensed", "tactile_encoding")


def feed(h: Any, value: Any) -> None:
    """``value`` into the hash in a canonical form: dict keys sorted, arrays by dtype, shape and bytes."""
    if isinstance(value, dict):
        for k in sorted(value, key=str):
            h.update(repr(k).encode())
            feed(h, value[k])
    elif isinstance(value, list | tuple):
        h.update(f"[{len(value)}".encode())
        for v in value:
            feed(h, v)
    elif isinstance(value, np.ndarray) or type(value).__module__.startswith("torch"):
        a = np.ascontiguousarray(to_host(value))
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())
    else:
        h.update(repr(value).encode())


def rollout(task: dict[str, Any], steps: int, envs: int) -> str:
    h = hashlib.sha256()
    args = ({"name": "tennis"}, ["all"], 19, envs, 3)
    env = make_batch_env(*args, task)
    rng = np.random.default_rng(11)
    feed(h, env.reset(5))
    for t in range(steps):
        if t == steps // 2:
            feed(h, env.reset(6))
        if t == 3 * steps // 4:
            state = env.get_state()
            feed(h, state)
            env = make_batch_env(*args, task)
            env.set_state(state)
        r = env.step(rng.uniform(-1.0, 1.0, (envs, 20)))
        feed(h, [r.obs, r.reward, r.terminated, r.truncated, r.reward_terms, r.successes, r.extras])
        feed(h, [env.privileged_state(), env.wrench])
    feed(h, env.get_state())
    feed(h, {k: v for k, v in env.frame(0).items() if k not in SENSED_FRAME_KEYS})
    return h.hexdigest()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--envs", type=int, default=3)
    a = p.parse_args()
    variants = {name: rollout(task, a.steps, a.envs) for name, task in VARIANTS.items()}
    total = hashlib.sha256("".join(f"{k}={v};" for k, v in variants.items()).encode()).hexdigest()
    print(json.dumps({"digest": total, "variants": variants}))


if __name__ == "__main__":
    main()
