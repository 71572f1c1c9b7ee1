"""``python -m tactile hold-region``: where an object comes to rest on the hand, measured.

The object is dropped on the hand ``drops`` times under the task's reset distribution (hand pose
noise, the cupped open pose, spawn noise, random orientation, mass, centre-of-mass, friction and
damping randomisation; no pushes and no action noise), the hand holds its start pose for
``settle_s`` seconds, and the object's final centre is taken relative to its nominal resting
point. The hold region is the 5th to 95th percentile box of those positions per world axis: the
catalog's ``hold_region`` (``mjcf/objects.toml``), from which target positions are drawn.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from tactile.shared import core
from tactile.shared.xp import to_host
from tactile.sim.factory import make_batch_env

SETTLE = {"random_forces": False, "action_noise": False}
"""What the measurement turns off: nothing pushes the object and the hand holds still."""


@dataclass
class RestPositions:
    """Settled object centres relative to the nominal resting point, and the drops."""

    object: str
    rest: np.ndarray
    """``[kept, 3]`` metres."""
    drops: int
    total: int

    def box(self, lo_pct: float = 5.0, hi_pct: float = 95.0) -> list[list[float]]:
        lo = np.percentile(self.rest, lo_pct, axis=0)
        hi = np.percentile(self.rest, hi_pct, axis=0)
        return [[round(float(a), 3), round(float(b), 3)] for a, b in zip(lo, hi)]

    def distance_to_rest(self, points: np.ndarray) -> np.ndarray:
        """Each point's distance to the nearest observed resting position, m."""
        return np.linalg.norm(points[:, None] - self.rest[None], axis=2).min(axis=1)


def measure(object_name: str, drops: int = 128, settle_s: float = 3.0, seed: int = 0, task: dict[str, Any] | None = None) -> RestPositions:
    """Drop ``object_name`` ``drops`` times and collect where it rests (drops excluded)."""
    env = make_batch_env({"name": object_name}, [], 0, drops, seed, {**SETTLE, **(task or {})})
    fell = np.zeros(drops, bool)
    for _ in range(max(1, int(round(settle_s / env.cfg.control_dt)))):
        r = env.step(np.zeros((drops, env.action_dim))).host()
        fell |= r.dropped | r.terminated | r.truncated
    q = env.obj_qadr
    rest = to_host(env.physics.qpos)[:, q : q + 3] - env.goal_centre
    return RestPositions(object_name, rest[~fell], int(fell.sum()), drops)


def main(args: Any) -> int:
    """Print the measured hold region of each object (a catalog line, or JSON)."""
    for name in args.object or [core.DEFAULT_OBJECT]:
        m = measure(name, drops=args.drops, settle_s=args.settle_s, seed=args.seed)
        out = {"object": name, "hold_region": m.box(), "dropped": m.drops, "drops": m.total}
        print(json.dumps(out) if args.json else f"{name}: hold_region = {m.box()}  ({m.drops} of {m.total} drops fell off)")
    return 0
