"""The batch-first environment interface that the learner and the recorder rely on.

One object steps ``num_envs`` environments with arrays shaped ``[N, ...]``. Nothing here assumes a
CPU: the arrays are numpy arrays on the CPU backend and torch tensors on the device of the MuJoCo
Warp backend (``tactile.shared.xp``); ``StepResult.host()`` and ``xp.to_host`` give numpy copies.

Conventions:
- ``reset()`` returns observations ``float32[N, obs_dim]``.
- ``step(actions)`` takes ``float32[N, action_dim]`` in ``[-1, 1]`` and auto-resets finished
  environments in the same call (IsaacGymEnvs style): the returned observation of a finished
  environment is the first observation of its next episode, and ``info`` carries the finished
  episode's statistics.
- ``privileged_state()`` is the asymmetric critic's input after the last ``reset``/``step``.
- ``get_state()``/``set_state()`` capture everything needed to continue bit-identically
  (simulator state, goals, counters, per-episode randomisation, RNG state).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any, Protocol

import numpy as np

from tactile.shared.xp import to_host


@dataclass
class StepResult:
    """What one batched step returns."""

    obs: np.ndarray
    """``float32[N, obs_dim]``, after auto-reset."""
    reward: np.ndarray
    """``float32[N]``, the total reward of the step."""
    terminated: np.ndarray
    """``bool[N]``: the episode ended by a drop or by reaching the maximum number of successes."""
    truncated: np.ndarray
    """``bool[N]``: the episode ended by the per-goal timeout (a time limit, for value bootstrap)."""
    reward_terms: dict[str, np.ndarray]
    """Each reward term, already scaled, ``float32[N]`` each; they sum to ``reward``."""
    successes: np.ndarray
    """``int[N]``: goals reached so far in the episode, counted before any auto-reset."""
    goal_reached: np.ndarray
    """``bool[N]``: a goal was reached at this step."""
    dropped: np.ndarray
    """``bool[N]``: the object was dropped at this step."""
    rot_error: np.ndarray
    """``float32[N]``: rotation error to the goal (rad) before any goal change or reset."""
    pos_error: np.ndarray
    """``float32[N]``: position error to the goal (m) before any goal change or reset."""
    extras: dict[str, Any] = field(default_factory=dict)
    """Anything else, by name."""

    def host(self) -> StepResult:
        """The same result as numpy arrays (copied from the device where the env computes on one)."""
        return replace(
            self,
            **{f.name: to_host(getattr(self, f.name)) for f in fields(self) if f.name not in ("reward_terms", "extras")},
            reward_terms={k: to_host(v) for k, v in self.reward_terms.items()},
            extras={k: to_host(v) for k, v in self.extras.items()},
        )


class BatchEnv(Protocol):
    """A batch of tactile in-hand manipulation environments."""

    num_envs: int
    obs_dim: int
    action_dim: int
    state_dim: int
    """Width of the privileged state (the asymmetric critic's input)."""

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Reset every environment; ``seed`` re-seeds the batch's random generator."""
        ...

    def step(self, actions: np.ndarray) -> StepResult:
        """Apply ``actions`` for one control step to every environment."""
        ...

    def privileged_state(self) -> np.ndarray:
        """``float32[N, state_dim]``: what the critic sees now, the same for every configuration."""
        ...

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue exactly from here (picklable)."""
        ...

    def set_state(self, state: dict[str, Any]) -> None:
        """Continue from a state returned by ``get_state``."""
        ...

    def frame(self, index: int) -> dict[str, Any]:
        """What a recorder needs of environment ``index`` at this moment (see ``tactile.sim.env``'s module doc)."""
        ...

    def scene_xml(self) -> str:
        """The compiled scene as MJCF text that loads in MuJoCo's viewer."""
        ...
