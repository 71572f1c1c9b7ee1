"""The study's task, in-hand re-orientation and re-positioning of a ball: its typed configuration,
reward, success and termination logic, and the observation layout.

One task, one file (MuJoCo Playground style). ``TaskConfig`` is the task's settings as the Rust
core declares them (``orchestrator/core/src/settings.rs``, every default with its source);
``TaskConfig.from_overrides`` is how runs change them (unknown keys and wrong types are errors,
raised by the core). The functions below are pure functions over a batch ``[N, ...]`` of numpy arrays
or torch tensors (``tactile.shared.xp``), so that both physics backends compute the task with the
same code: numpy on the CPU backend, torch on the Warp device. "IGE" = IsaacGymEnvs, the study's
code base.
"""

from __future__ import annotations

from tactile.shared import core, quat
from tactile.shared.settings import Settings, not_a_choice
from tactile.shared.xp import Array, astype, ns


class TaskConfig(Settings):
    """Every setting of the task, as the Rust core declares it (``tactile plan reference`` lists
    each with its unit, default and source). Units: metres, radians, seconds, newtons."""

    SECTION = "task"

    def substeps(self, timestep: float) -> int:
        """Physics steps per control step; the control period must be a multiple of ``timestep``."""
        n = round(self.control_dt / timestep)
        if n < 1 or abs(n * timestep - self.control_dt) > 1e-9:
            raise ValueError(f"control_dt {self.control_dt} is not a multiple of the model timestep {timestep}")
        return int(n)

    def goal_timeout_steps(self) -> int:
        return max(1, int(round(self.goal_timeout_s / self.control_dt)))


# ------------------------------------------------------------------------------------------------
# Reward, success, termination.


def goal_errors(obj_pos: Array, obj_quat: Array, goal_pos: Array, goal_quat: Array) -> tuple[Array, Array]:
    """``(pos_error [N], rot_error [N])``."""
    return ns(obj_pos).linalg.norm(obj_pos - goal_pos, axis=-1), quat.angle_between(obj_quat, goal_quat)


def is_dropped(cfg: TaskConfig, obj_pos: Array, pos_error: Array, palm_z: float) -> Array:
    """Object too far from the target or too low under the palm surface."""
    return (pos_error >= cfg.fall_distance) | (obj_pos[..., 2] < palm_z - cfg.drop_below_palm)


def is_success(cfg: TaskConfig, pos_error: Array, rot_error: Array, dropped: Array) -> Array:
    """The goal is reached: rotation within tolerance (and position, when a position tolerance is
    set), and not dropped."""
    ok = (rot_error < cfg.success_tolerance) & ~dropped
    if cfg.position_tolerance > 0:
        ok &= pos_error < cfg.position_tolerance
    return ok


def reward_terms(
    cfg: TaskConfig,
    pos_error: Array,
    rot_error: Array,
    prev_pos_error: Array,
    prev_rot_error: Array,
    actions: Array,
    goal_reached: Array,
    dropped: Array,
    timed_out: Array,
) -> dict[str, Array]:
    """Each term of ``R = -alpha d - beta r - gamma |a|^2 + S - F`` (plus IGE's timeout penalty),
    already scaled, ``float32[N]`` each. They sum to the reward. ``prev_*_error`` are the errors to
    the same goal after the previous step (the baselines of the ``progress`` forms).

    ``actions`` are the policy's actions as the task applies them (clipped and smoothed, without
    the action noise). What each form pays for dropping, holding and turning is computed by
    ``tactile.sim.incentives``."""
    xp = ns(rot_error)
    if cfg.rot_reward_form == "linear":
        rot = -cfg.rot_reward_scale * rot_error
    elif cfg.rot_reward_form == "inverse":
        rot = cfg.rot_reward_scale / (xp.abs(rot_error) + cfg.rot_eps)
    elif cfg.rot_reward_form == "progress":  # the rotation error this step removed (OpenAI 2018)
        rot = cfg.rot_reward_scale * (prev_rot_error - rot_error)
    else:
        raise ValueError(f"task.rot_reward_form `{cfg.rot_reward_form}` is not linear, inverse or progress")
    if cfg.dist_reward_form == "linear":
        dist = -cfg.dist_reward_scale * pos_error
    elif cfg.dist_reward_form == "progress":  # the position error this step removed
        dist = cfg.dist_reward_scale * (prev_pos_error - pos_error)
    else:
        raise ValueError(f"task.dist_reward_form `{cfg.dist_reward_form}` is not linear or progress")
    terms = {
        "distance": dist,
        "rotation": rot,
        "action": -cfg.action_penalty_scale * xp.sum(xp.square(actions), axis=-1),
        "success": cfg.success_bonus * astype(goal_reached, "float64"),
        "fall": -cfg.fall_penalty * astype(dropped, "float64"),
        "timeout": -cfg.timeout_penalty * astype(timed_out, "float64"),
    }
    return {k: astype(v, "float32") for k, v in terms.items()}


def total_reward(terms: dict[str, Array]) -> Array:
    first = next(iter(terms.values()))
    out = ns(first).zeros_like(first)
    for v in terms.values():
        out = out + v
    return astype(out, "float32")


# ------------------------------------------------------------------------------------------------
# Observation layout.


def base_layout(obs_space: str) -> list[tuple[str, int]]:
    """Named blocks of the base observation, in order."""
    if obs_space == "openai":
        return [("fingertip_pos", 15), ("object_pos", 3), ("relative_quat", 4), ("last_action", 20)]
    if obs_space == "blind":
        # No object pose at all: only touch and the hand's own state say where the object is.
        return [("fingertip_pos", 15), ("target_pos", 3), ("last_action", 20)]
    if obs_space not in ("study", "study_joints"):
        raise not_a_choice("task", "obs_space", obs_space)
    blocks = [
        ("fingertip_pos", 15),
        ("object_pos", 3),
        ("object_quat", 4),
        ("target_pos", 3),
        ("object_minus_target", 3),
        ("relative_quat", 4),
        ("last_action", 20),
    ]
    if obs_space == "study_joints":
        blocks += [("joint_pos", 24), ("joint_vel", 24)]
    return blocks


def obs_layout(obs_space: str, tactile_slots: int) -> list[tuple[str, int]]:
    """The full layout: base blocks then ``tactile_slots`` blocks of 6 (force xyz, torque xyz)."""
    return base_layout(obs_space) + [(f"tactile_{k}", 6) for k in range(tactile_slots)]


STATE_LAYOUT: list[tuple[str, int]] = [
    ("joint_pos", 24),
    ("joint_vel", 24),
    ("object_pos", 3),
    ("object_quat", 4),
    ("object_linvel", 3),
    ("object_angvel", 3),
    ("target_pos", 3),
    ("target_quat", 4),
    ("object_minus_target", 3),
    ("relative_quat", 4),
    ("fingertip_pos", 15),
    ("last_action", 20),
    ("region_wrench", 6 * core.NUM_REGIONS),
]
"""The asymmetric critic's privileged state: clean (no observation noise) and the same for every
configuration of a sweep (all 19 region wrenches whatever the policy sees), so configurations differ
only in what the policy observes. Velocities and wrenches are scaled as in the observation (IGE §1.3
``full_state`` has the same kinds of entries, with dof forces and fingertip velocities instead of the
region wrenches)."""


def state_dim() -> int:
    return sum(n for _, n in STATE_LAYOUT)


def obs_dim(obs_space: str, tactile_slots: int) -> int:
    return sum(n for _, n in obs_layout(obs_space, tactile_slots))
