"""What a task's reward pays for dropping the ball, holding it still and turning it to its goals.

A reward is code whose optimum must be checked. This module computes, for one task's settings, the
discounted value of three reference behaviours, each a sequence of per-step errors fed to the
env's own reward code (``tactile.sim.task.reward_terms``):

- ``drop``: the ball rolls off at once: over ``FALL_STEPS`` steps its distance to the goal position
  grows from where it rested to ``fall_distance``, its orientation unchanged, and the episode ends
  with the drop (terminated: nothing follows).
- ``hold``: the ball stays where it rests, ``d_hold`` from the goal position and ``r0`` from the goal
  orientation, the actions zero; each goal times out (truncated, with the timeout penalty) and the
  next one is as far away.
- ``turn``: the hand turns the ball toward each goal at a constant rate that reaches it in half the
  goal timeout (actions of 0.5 on every joint), then the next goal is as far; the episode ends at
  ``max_consecutive_successes`` goals (terminated).

Values use the learner's ``gamma``; at a time-out the value continues (rl_games' ``value_bootstrap``
adds γ·V at a truncation, so a behaviour that repeats forever is worth its cycle's discounted
return / (1 - γ^cycle)); without ``value_bootstrap`` a truncated episode ends there. A reward has
the right incentives when ``drop < hold < turn``: the learner gains from keeping the ball and gains
more from doing the task.

``r0`` is the mean starting angle of the task's goal distribution (uniform on SO(3): π/2 + 2/π =
2.21 rad; ``near`` and ``axis``: the middle of ``goal_angle_range``); ``d_hold`` is the mean
distance between two independent points of the object's hold region (where a ball rests, and where
its goal position is drawn; ``goal_pos_range`` when the task sets one), by a fixed-seed Monte Carlo.
``tests/test_incentives.py`` checks every shipped plan, and checks these inputs against the env.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tactile.shared.settings import resolve
from tactile.sim import constants as C
from tactile.sim import task as T
from tactile.sim.factory import make_batch_env

FALL_STEPS = 10
"""Control steps a ball takes to roll off the hand and be counted dropped (0.5 s)."""

TURN_ACTION = 0.5
"""The magnitude of every joint's action while turning (what the action penalty charges)."""

UNIFORM_MEAN_ANGLE = math.pi / 2 + 2 / math.pi
"""Mean rotation angle of a rotation uniform on SO(3) (the density of the angle is (1 - cos θ)/π)."""


@dataclass(frozen=True)
class Values:
    """The discounted value of each reference behaviour, with the inputs they rest on."""

    drop: float
    hold: float
    turn: float
    r0: float
    d_hold: float
    steps_per_goal: int

    def ordered(self) -> bool:
        """``drop < hold < turn``: keeping the ball pays, doing the task pays more."""
        return self.drop < self.hold < self.turn

    def as_dict(self) -> dict[str, float]:
        return {"drop": self.drop, "hold": self.hold, "turn": self.turn, "r0": self.r0, "d_hold": self.d_hold, "steps_per_goal": float(self.steps_per_goal)}


def start_angle(cfg: T.TaskConfig) -> float:
    """The mean rotation error of a freshly drawn goal (see the module doc)."""
    if cfg.goal_rotation == "uniform":
        return UNIFORM_MEAN_ANGLE
    if cfg.goal_rotation in ("near", "axis"):
        lo, hi = cfg.goal_angle_range
        return 0.5 * (float(lo) + float(hi))
    raise ValueError(f"task.goal_rotation `{cfg.goal_rotation}` is not uniform, near or axis")


def hold_distance(cfg: T.TaskConfig, hold_region: Sequence[Sequence[float]], samples: int = 20000) -> float:
    """Mean distance between a resting ball (uniform in ``hold_region``) and its goal position
    (uniform in ``goal_pos_range``, or the hold region when it is unset), fixed seed."""
    rng = np.random.default_rng(0)
    rest_box = np.asarray(hold_region, dtype=float)
    goal_box = np.asarray(cfg.goal_pos_range if cfg.goal_pos_range is not None else hold_region, dtype=float)
    rest = rng.uniform(rest_box[:, 0], rest_box[:, 1], (samples, 3))
    goal = rng.uniform(goal_box[:, 0], goal_box[:, 1], (samples, 3))
    return float(np.linalg.norm(rest - goal, axis=1).mean())


def _rewards(
    cfg: T.TaskConfig,
    pos: np.ndarray,
    rot: np.ndarray,
    prev_pos: np.ndarray,
    prev_rot: np.ndarray,
    action: float,
    reached: np.ndarray,
    dropped: np.ndarray,
    timed_out: np.ndarray,
) -> np.ndarray:
    """The env's reward for a sequence of steps (``reward_terms`` over a batch of steps)."""
    actions = np.full((len(pos), C.NUM_ACTIONS), action)
    terms = T.reward_terms(cfg, pos, rot, prev_pos, prev_rot, actions, reached, dropped, timed_out)
    return np.asarray(T.total_reward(terms), dtype=np.float64)


def _discounted(rewards: np.ndarray, gamma: float) -> float:
    return float(np.sum(rewards * gamma ** np.arange(len(rewards))))


def values(cfg: T.TaskConfig, gamma: float, value_bootstrap: bool, hold_region: Sequence[Sequence[float]]) -> Values:
    """The three reference behaviours' values under ``cfg``'s reward (see the module doc)."""
    r0, d = start_angle(cfg), hold_distance(cfg, hold_region)
    tol = float(cfg.success_tolerance)
    steps = int(cfg.goal_timeout_steps())
    no = np.zeros

    # Drop: the distance grows to the fall distance over FALL_STEPS; the last step is the drop.
    k = FALL_STEPS
    pos = np.linspace(d, float(cfg.fall_distance), k + 1)
    dropped = no(k, bool)
    dropped[-1] = True
    rot = np.full(k, r0)
    drop = _discounted(_rewards(cfg, pos[1:], rot, pos[:-1], rot, 0.0, no(k, bool), dropped, no(k, bool)), gamma)

    # Hold: one goal's timeout cycle, repeated when time-outs are bootstrapped.
    held = np.full(steps, d)
    rot = np.full(steps, r0)
    timed_out = no(steps, bool)
    timed_out[-1] = True
    cycle = _discounted(_rewards(cfg, held, rot, held, rot, 0.0, no(steps, bool), no(steps, bool), timed_out), gamma)
    hold = cycle / (1.0 - gamma**steps) if value_bootstrap else cycle

    # Turn: reach each goal in half the timeout at a constant rate, then the next one.
    n = max(1, steps // 2)
    path = np.linspace(r0, 0.99 * min(tol, r0), n + 1)
    reached = no(n, bool)
    reached[-1] = True
    held = np.full(n, d)
    per_goal = _discounted(_rewards(cfg, held, path[1:], held, path[:-1], TURN_ACTION, reached, no(n, bool), no(n, bool)), gamma)
    goals = int(cfg.max_consecutive_successes)
    ratio = gamma**n
    turn = per_goal * (1.0 - ratio**goals) / (1.0 - ratio) if goals > 0 else per_goal / (1.0 - ratio)
    return Values(drop=drop, hold=hold, turn=turn, r0=r0, d_hold=d, steps_per_goal=n)


def plan_values(task: Mapping[str, Any], learner: Mapping[str, Any], hold_region: Sequence[Sequence[float]]) -> Values:
    """``values`` for a plan's ``[task]`` and ``[learner]`` tables (overrides of the defaults)."""
    cfg = T.TaskConfig.from_overrides(dict(task))
    lv = resolve("learner", dict(learner))
    return values(cfg, float(lv["gamma"]), bool(lv["value_bootstrap"]), hold_region)


# ------------------------------------------------------------------------------------------------
# The hand told to hold still, in the env itself.


def zero_action_drift(object_name: str, task: dict[str, Any], num_envs: int, steps: int = 150, seed: int = 0, settle: int = 20) -> dict[str, float]:
    """What ``steps`` zero-action control steps do to the hand and the ball in ``num_envs`` worlds
    of the task ``task`` (overrides of the defaults): the share of balls that fell, the rms drift of
    the commanded joint targets and the share of them that reached a joint limit, and how far the
    fingertips moved after ``settle`` steps (mean and largest over the worlds that kept their ball)
    and before them. ``python_worker/benchmarks/drift.py`` prints it per noise setting."""

    env = make_batch_env({"name": object_name}, [], 0, num_envs, seed, task)
    zero = np.zeros((num_envs, env.action_dim))
    start_targets = np.array(env.targets, copy=True)
    ended = np.zeros(num_envs, dtype=bool)
    dropped = np.zeros(num_envs, dtype=bool)
    tips0: np.ndarray | None = None
    tips_first: np.ndarray | None = None
    for t in range(steps):
        out = env.step(zero)
        dropped |= np.asarray(out.dropped) & ~ended
        ended |= np.asarray(out.extras["done"])
        tips = np.array(env.physics.xpos[:, env.fingertip_ids], copy=True)  # [N, 5, 3] world
        if t == 0:
            tips_first = tips
        if t == settle - 1:
            tips0 = tips
    assert tips0 is not None and tips_first is not None
    kept = ~ended
    moved = np.linalg.norm(tips - tips0, axis=-1).max(axis=1)[kept]
    settled = np.linalg.norm(tips0 - tips_first, axis=-1).max(axis=1)[kept]
    drift = np.asarray(env.targets)[kept] - start_targets[kept]
    lo, hi = env.ctrl_lo, env.ctrl_hi
    at_limit = (
        (np.isclose(np.asarray(env.targets)[kept], lo) | np.isclose(np.asarray(env.targets)[kept], hi))
        & ~np.isclose(start_targets[kept], lo)
        & ~np.isclose(start_targets[kept], hi)
    )
    return {
        "dropped_share": float(dropped.mean()),
        "target_drift_rms_rad": float(np.sqrt(np.mean(drift**2))) if kept.any() else float("nan"),
        "targets_at_limit_share": float(at_limit.mean()) if kept.any() else float("nan"),
        "fingertip_moved_mean_mm": float(moved.mean() * 1000) if kept.any() else float("nan"),
        "fingertip_moved_max_mm": float(moved.max() * 1000) if kept.any() else float("nan"),
        "fingertip_settle_mean_mm": float(settled.mean() * 1000) if kept.any() else float("nan"),
        "worlds": float(num_envs),
    }
