"""Learning on the real MuJoCo env (``tactile.sim.env``): a short, seeded run on an easier setting of the
task improves the episode return clearly (the acceptance criterion's learning test)."""

from __future__ import annotations

import io
import json

import torch

from tactile.learn.train import run_train
from tactile.shared.protocol_io import Protocol

from dummy_env import make_spec, write_spec

torch.set_num_threads(1)

NO_RANDOMISATION = {
    k: False
    for k in (
        "randomize_mass",
        "randomize_com",
        "randomize_friction",
        "randomize_damping",
        "action_noise",
        "gravity_noise",
        "random_forces",
        "obs_noise",
    )
}

HOLD_THE_BALL = {
    **NO_RANDOMISATION,
    # the target position is the ball's nominal resting position, and the ball counts as dropped
    # 5 cm from it: a random policy rolls it off that disc within a few seconds
    "goal_pos_range": [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]],
    "fall_distance": 0.05,
    "hand_pose_noise": 0.0,
    "object_pos_noise": 0.0,
    # short episodes: a goal times out after 2 s (40 steps), without penalty
    "goal_timeout_s": 2.0,
    "timeout_penalty": 0.0,
    # a small positive per-step margin (0.12 to 0.5; inverse rotation term with a wide epsilon),
    # a little distance shaping (-2 d), the default drop penalty (-50), no success bonus
    "rot_reward_form": "inverse",
    "rot_reward_scale": 0.5,
    "rot_eps": 1.0,
    "dist_reward_scale": 2.0,
    "success_bonus": 0.0,
}
"""The easier setting: keep the ball on the palm for 2 s (documented in docs/training.md)."""

LEARNER = {"dense_units": 64, "lstm_units": 64, "learning_rate": 3e-3, "lr_schedule": "constant"}
EPOCHS, NUM_ENVS, HORIZON, SEED = 30, 16, 32, 1
WINDOW = 5


def train_hold_the_ball(run_dir, learner_overrides=None) -> list[dict]:
    """Train on ``HOLD_THE_BALL``; the rows of ``metrics.jsonl``."""
    from tactile.sim import factory as env_mod
    learner = {**LEARNER, **(learner_overrides or {})}
    spec = make_spec(epochs=EPOCHS, num_envs=NUM_ENVS, horizon=HORIZON, checkpoint_every=0, eval_episodes=0,
                     seed=SEED, learner=learner, task=HOLD_THE_BALL)
    write_spec(run_dir, spec)
    assert run_train(run_dir, Protocol(io.StringIO()), env_mod.make_batch_env) == 0
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def pooled(rows: list[dict], key: str) -> float:
    """Mean of ``key`` over the episodes finished in ``rows`` (each epoch weighted by its count)."""
    n = sum(r["episodes_finished"] for r in rows if r[key] is not None)
    assert n > 0, "no finished episodes"
    return sum(r[key] * r["episodes_finished"] for r in rows if r[key] is not None) / n


def summarise(rows: list[dict]) -> dict[str, float]:
    first, last = rows[:WINDOW], rows[-WINDOW:]
    return {
        "return_first": pooled(first, "episode_return"),
        "return_last": pooled(last, "episode_return"),
        "drop_first": pooled(first, "drop_rate"),
        "drop_last": pooled(last, "drop_rate"),
    }


def test_real_env_learns_to_hold_the_ball(tmp_path):
    """The policy's episode return improves clearly within 30 short epochs on the real env.

    Easier setting (``HOLD_THE_BALL``, task overrides only): no domain randomisation, no reset
    noise, the target position fixed at the ball's resting position, a drop when the ball is 5 cm
    from it (``fall_distance`` 0.05, default 0.24), 2 s goal timeout without penalty, no success
    bonus, a small positive per-step reward (inverse rotation term 0.5 / (r + 1)) plus -2 d distance
    shaping, and the default -50 drop penalty. Holding the ball for the 40 steps scores about +5,
    a drop about -50. Learner: dense 64 / LSTM 64, constant learning rate 3e-3; 16 envs x 32 steps
    x 30 epochs (15 360 env steps), seed 1, one torch thread: deterministic.

    Why it shows learning: the initial policy (Gaussian, std 1, on relative joint targets) moves
    the fingers so much that they knock the ball off the 5 cm disc in ~99 % of episodes, after
    ~12 steps (return ~ -48); the hand kept still would hold it (zero actions: no drop, return
    +5.1). Raising the return needs the policy to learn finger motions that keep the
    ball on the palm, which PPO does within the budget (measured 2026-12-15 with the default
    learner, the separate value network included, seed 1: pooled return of the first / last 5
    epochs -48.5 -> -11.3, drop rate 1.00 -> 0.30). Not trivially true: with ``learning_rate``
    1e-8 (a frozen policy; the input normalisers still update) the same run stays at
    -48.9 -> -48.4, drop rate 1.00 -> 0.99, and the assertion fails.
    """
    rows = train_hold_the_ball(tmp_path)
    assert [r["epoch"] for r in rows] == list(range(1, EPOCHS + 1))
    s = summarise(rows)
    print("hold-the-ball first/last 5 epochs:", {k: round(v, 2) for k, v in s.items()},
          "returns:", [None if r["episode_return"] is None else round(r["episode_return"], 1) for r in rows])
    assert s["drop_first"] > 0.8, s  # the task is not solved from the start
    assert s["return_last"] > s["return_first"] + 20.0, s
    assert s["drop_last"] < 0.5 * s["drop_first"], s
