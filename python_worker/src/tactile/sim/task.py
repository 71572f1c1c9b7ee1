"""The study's task, in-hand re-orientation and re-positioning of a ball: its typed configuration,
reward, success and termination logic, and the observation layout.

One task, one file (MuJoCo Playground style). ``TaskConfig`` holds every setting with its default
and source; ``TaskConfig.from_overrides`` is how runs change it (unknown keys and wrong types are
errors). The functions below are pure numpy over a batch ``[N, ...]`` so that the batch env (and a
GPU port) share them. Citations: "study" = Almeida et al., ICNSC 2025; "IGE" = IsaacGymEnvs, the
study's code base (§1.2: `cfg/task/ShadowHandOpenAI_FF.yaml`; §1.3: observations, §1.4: reward,
§1.5/§1.6: resets, §1.7: actions, all in `tasks/shadow_hand.py`; §1.8: `task.randomization_params`
of that config); "OpenAI T." = the tables of OpenAI et al., "Learning Dexterous In-Hand
Manipulation" (2018); "GR" = Gymnasium-Robotics' `shadow_dexterous_hand/manipulate.py`;
"Playground" = MuJoCo Playground's LEAP hand `reorient.py`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from dataclasses import dataclass
from typing import Any

import numpy as np

OBS_SPACES = ("study", "study_joints", "openai")
"""Named base observation spaces:

- ``study`` (52): fingertips 15, object pos 3, object quat 4, target pos 3, object-target 3,
  relative quat 4, last action 20 (the study's "52-dimensional" baseline, our decomposition: the
  study does not list its 52 values).
- ``study_joints`` (100): ``study`` + 24 hand joint angles + 24 joint velocities (x ``joint_vel_scale``),
  the "observational spaces featuring joint angles and velocities" the study also tried.
- ``openai`` (42): IsaacGymEnvs' ``openai`` observation: fingertips 15, object pos 3, relative quat 4,
  last action 20 (IGE §1.3).
"""

GOAL_ROTATIONS = ("uniform", "near")
"""How target orientations are drawn (see ``TaskConfig.goal_rotation``)."""

ROT_REWARD_FORMS = ("linear", "inverse")
"""``linear``: the study's ``-beta * r``. ``inverse``: IsaacGymEnvs' ``+beta / (|r| + rot_eps)``."""


@dataclass(frozen=True)
class TaskConfig:
    """Every setting of the task. Units: metres, radians, seconds, newtons."""

    # --- timing --------------------------------------------------------------------------------
    control_dt: float = 0.05
    """Seconds per env step: 20 Hz control (IGE §1.2: controlFrequencyInv 3 at sim dt 1/60).
    Substeps = control_dt / model timestep (0.002 s in the Gymnasium-Robotics XML) = 25."""
    goal_timeout_s: float = 8.0
    """Per-goal time limit; the episode is truncated when a goal is not reached in time
    (IGE §1.2 resetTime 8 s with the timer reset on each success, §1.5; OpenAI 8 s)."""
    max_consecutive_successes: int = 50
    """Episode ends (terminated) after this many goals; 0 = no limit (IGE §1.2, OpenAI §5.1)."""

    # --- success and failure ---------------------------------------------------------------------
    success_tolerance: float = 0.1
    """Rotation error below which the goal orientation is reached, rad (study: 0.1 rad; IGE base
    ShadowHand.yaml 0.1)."""
    position_tolerance: float = 0.0
    """Position error below which the goal position counts as reached, m; 0 = position is not part
    of success (IGE §1.4: success is the rotation alone; position enters the reward as ``-alpha d``).
    Gymnasium-Robotics uses 0.01 (GR distance_threshold)."""
    fall_distance: float = 0.24
    """Drop when the object is this far from the target position, m (IGE §1.2 fallDistance)."""
    drop_below_palm: float = 0.05
    """Drop when the object centre falls this far below the palm surface, m (our choice: with the
    hand facing up a ball that rolls off falls below the palm long before it is 0.24 m away)."""

    # --- reward R = -alpha d - beta r - gamma |a|^2 + S - F (study eq. 1) -----------------------
    dist_reward_scale: float = 10.0
    """alpha (IGE §1.2 distRewardScale -10)."""
    rot_reward_scale: float = 1.0
    """beta (IGE §1.2 rotRewardScale 1.0)."""
    rot_reward_form: str = "linear"
    """``linear`` (study) or ``inverse`` (IGE §1.4, ``beta / (|r| + rot_eps)``)."""
    rot_eps: float = 0.1
    """Epsilon of the inverse form (IGE §1.2 rotEps)."""
    action_penalty_scale: float = 0.0002
    """gamma (IGE §1.2 actionPenaltyScale -0.0002)."""
    success_bonus: float = 250.0
    """S, added at the step a goal is reached (IGE §1.2 reachGoalBonus)."""
    fall_penalty: float = 50.0
    """F, subtracted at a drop (IGE §1.2 fallPenalty -50)."""
    timeout_penalty: float = 25.0
    """Subtracted when a goal times out (IGE §1.4: 0.5 * fall penalty when max successes > 0)."""

    # --- actions ---------------------------------------------------------------------------------
    action_scale: float = 1.0 / 3.0
    """Relative control: ``target += action_scale * a`` rad per step, a in [-1, 1], then clipped to the
    actuator ctrl range (IGE §1.7 relative mode: dofSpeedScale 20 x dt 1/60 = 0.333 rad per step)."""
    action_ema: float = 1.0
    """Moving average of actions, ``a_s = ema * a + (1 - ema) * a_s_prev``; 1 = off (IGE §1.2 uses
    0.3 on absolute targets)."""

    # --- reset distribution ----------------------------------------------------------------------
    hand_pose_noise: float = 0.2
    """Initial hand joints = 0 (open, facing up) + this fraction of U(lower, upper) per joint,
    clipped to the limits (IGE §1.2 resetDofPosRandomInterval 0.2, §1.6)."""
    object_pos_noise: float = 0.01
    """Uniform noise on the object's spawn position per axis, m (IGE §1.2 resetPositionNoise)."""
    spawn_clearance: float = 0.01
    """Height of the object's lowest point above the palm surface at spawn, m ("dropped slightly
    above it", study)."""
    hand_mcp_flex: float = 0.3
    """Flexion of the four fingers' MCP joints (J2) added to the open pose at reset, rad (our
    choice: on the flat hand a 10 cm softball rolls off over the fingers in 29 of 32 drops within
    5 s; 0.3 rad, a slightly cupped open hand, keeps it; docs/environment.md)."""
    goal_pos_range: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] | None = None
    """Target position = the object's nominal resting position + U(range) per world axis, m;
    unset = the object's measured hold region (``hold_region`` in ``mjcf/objects.toml``: where the
    object comes to rest on the hand under the reset distribution). GR §2.4 uses
    ((-0.04, 0.04), (-0.06, 0.02), (0, 0.06)) for the egg, mostly out of reach of a resting ball."""
    goal_rotation: str = "uniform"
    """``uniform``: target orientations uniform on SO(3) (study: "randomly sampled"; IGE §1.6).
    ``near``: the object's current orientation turned by an angle U(``goal_angle_range``) about a
    uniformly random axis (an easier task for curricula and CPU budgets)."""
    goal_angle_range: tuple[float, float] = (0.0, 3.141592653589793)
    """Angle range of ``near`` targets, rad."""
    random_object_rotation: bool = True
    """Initial object orientation uniform on SO(3) (IGE §1.6 uses rotations about x then y)."""

    # --- observation -----------------------------------------------------------------------------
    obs_space: str = "study"
    """Base observation space, one of ``OBS_SPACES``."""
    fingertips: str = "body"
    """Observed fingertip points: ``body`` = origins of the distal body frames (IGE §1.3) or
    ``site`` = OpenAI's ``robot0:S_*tip`` marker sites (about 2.6 cm further out)."""
    tactile_force_scale: float = 1.0
    """Observation = force (N) x this (our choice: a resting 58 g ball gives 0.57; IGE §1.3 scales
    fingertip force-torque by 10 and clips at 5, which would saturate at 0.5 N)."""
    tactile_torque_scale: float = 100.0
    """Observation = torque about the region centre (N m) x this (1 N at 1 cm -> 1)."""
    joint_vel_scale: float = 0.2
    """Joint velocities in ``study_joints`` (IGE §1.3 vel_obs_scale 0.2)."""
    clip_obs: float = 10.0
    """Observations are clipped to +-clip_obs; 0 = off (IGE §1.2 clipObservations 5.0)."""
    tactile_average: bool = False
    """Average region wrenches over the control step's substeps instead of the last substep's value
    (measured about 20 % slower per env step)."""
    sensor_mode: str = "geom"
    """Which contacts the regions see: ``geom`` (any partner of the link geom), ``object`` or
    ``python_object`` (hand-object only), see ``tactile.sim.sensors.SENSOR_MODES``."""
    tactile_noise_force: float = 0.0
    """Gaussian noise std on region forces, N (the study adds noise but gives no value)."""
    tactile_noise_torque: float = 0.0
    """Gaussian noise std on region torques, N m."""

    # --- domain randomisation (per episode unless stated) -------------------------------------
    randomize_mass: bool = True
    mass_range: tuple[float, float] = (0.5, 1.5)
    """Object mass x U(range) (OpenAI T.1, IGE §1.8)."""
    randomize_com: bool = True
    com_range: float = 0.005
    """Object centre of mass + U(+-com_range) per axis on top of the spec's ``com_offset``, m
    (Playground cube COM +-5 mm; the study randomises "non-uniform mass distributions")."""
    randomize_friction: bool = True
    friction_range: tuple[float, float] = (0.7, 1.3)
    """Object sliding friction x U(range) (OpenAI T.1, IGE §1.8)."""
    randomize_damping: bool = True
    damping_range: tuple[float, float] = (0.3, 3.0)
    """Hand joint damping x logU(range), per joint (OpenAI T.1, IGE §1.8)."""
    action_noise: bool = True
    action_noise_std: float = 0.05
    """Additive Gaussian action noise per step, before clipping (IGE §1.8 uncorrelated 0.05)."""
    action_noise_corr_std: float = 0.015
    """Additive Gaussian action offset drawn per episode (IGE §1.8 correlated 0.015)."""
    gravity_noise: bool = True
    gravity_noise_std: float = 0.4
    """Gravity + N(0, std) per axis, m/s^2 (OpenAI T.1, IGE §1.8)."""
    random_forces: bool = True
    force_prob_range: tuple[float, float] = (0.001, 0.1)
    """Per-step probability of a new random push, drawn logU(range) per episode (IGE §1.2)."""
    force_scale: float = 1.0
    """Push = N(0, 1) x object mass x force_scale per world axis, N (IGE §1.7; OpenAI 1 m/s^2 x mass)."""
    force_decay: float = 0.99
    force_decay_interval: float = 0.08
    """The push decays by force_decay per force_decay_interval seconds (IGE §1.2, OpenAI 0.99/80 ms)."""
    obs_noise: bool = True
    fingertip_noise_std: float = 0.002
    fingertip_noise_corr_std: float = 0.001
    """Fingertip position noise, m: uncorrelated per step / correlated per episode (OpenAI T.7)."""
    object_pos_noise_std: float = 0.001
    object_pos_noise_corr_std: float = 0.005
    """Object position noise, m: uncorrelated per step / correlated per episode (OpenAI T.7)."""

    # ------------------------------------------------------------------------------------------
    def __post_init__(self) -> None:
        if self.obs_space not in OBS_SPACES:
            raise ValueError(f"obs_space `{self.obs_space}` unknown; expected one of {', '.join(OBS_SPACES)}")
        if self.rot_reward_form not in ROT_REWARD_FORMS:
            raise ValueError(f"rot_reward_form `{self.rot_reward_form}` unknown; expected one of {', '.join(ROT_REWARD_FORMS)}")
        from tactile.sim.sensors import SENSOR_MODES

        if self.sensor_mode not in SENSOR_MODES:
            raise ValueError(f"sensor_mode `{self.sensor_mode}` unknown; expected one of {', '.join(SENSOR_MODES)}")
        if self.goal_rotation not in GOAL_ROTATIONS:
            raise ValueError(f"goal_rotation `{self.goal_rotation}` unknown; expected one of {', '.join(GOAL_ROTATIONS)}")
        if self.fingertips not in ("body", "site"):
            raise ValueError(f"fingertips `{self.fingertips}` unknown; expected body or site")
        if not self.control_dt > 0 or not self.goal_timeout_s > 0:
            raise ValueError("control_dt and goal_timeout_s must be positive")
        if not 0 < self.action_ema <= 1:
            raise ValueError(f"action_ema must be in (0, 1], got {self.action_ema}")

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_overrides(cls, overrides: dict[str, Any] | None = None) -> TaskConfig:
        """Defaults with ``overrides`` applied. Unknown keys raise ``ValueError`` with a suggestion;
        values of the wrong type raise ``ValueError`` naming the expected type."""
        overrides = dict(overrides or {})
        names = cls.field_names()
        hints = typing.get_type_hints(cls)
        values: dict[str, Any] = {}
        for key, value in overrides.items():
            if key not in names:
                close = difflib.get_close_matches(key, names, n=1)
                hint = f" (did you mean `{close[0]}`?)" if close else ""
                raise ValueError(f"unknown task setting `{key}`{hint}; valid settings: {', '.join(names)}")
            values[key] = _coerce(key, value, hints[key])
        return cls(**values)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def substeps(self, timestep: float) -> int:
        """Physics steps per control step; the control period must be a multiple of ``timestep``."""
        n = round(self.control_dt / timestep)
        if n < 1 or abs(n * timestep - self.control_dt) > 1e-9:
            raise ValueError(f"control_dt {self.control_dt} is not a multiple of the model timestep {timestep}")
        return int(n)

    def goal_timeout_steps(self) -> int:
        return max(1, int(round(self.goal_timeout_s / self.control_dt)))


def _coerce(key: str, value: Any, hint: Any) -> Any:
    """Check ``value`` against the field's annotation; ints are accepted for floats, lists for tuples."""
    origin = typing.get_origin(hint)
    bad = ValueError(f"task setting `{key}` expects {_type_name(hint)}, got {value!r} ({type(value).__name__})")
    if hint is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise bad
        return bool(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise bad
        return int(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise bad
        v = float(value)
        if not math.isfinite(v):
            raise bad
        return v
    if hint is str:
        if not isinstance(value, str):
            raise bad
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise bad
        return tuple(_coerce(key, v, a) for v, a in zip(value, args))
    raise bad


def _type_name(hint: Any) -> str:
    if typing.get_origin(hint) is tuple:
        return "a list of [" + ", ".join(_type_name(a) for a in typing.get_args(hint)) + "]"
    return getattr(hint, "__name__", str(hint))


# ------------------------------------------------------------------------------------------------
# Quaternions (MuJoCo order w, x, y, z), batched over leading axes.


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` over leading axes."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def relative_quat(q_obj: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
    """``q_obj ⊗ conj(q_goal)`` (IGE §1.3, in wxyz)."""
    return quat_mul(q_obj, quat_conj(q_goal))


def rotation_error(q_obj: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
    """Angle between two orientations in [0, pi], double-cover safe:
    ``2 asin(min(1, |xyz of q_obj ⊗ conj(q_goal)|))`` (IGE §1.4). Inputs need not be unit."""
    v = relative_quat(q_obj, q_goal)
    # |xyz| / |q| of the product = |xyz| of the product of the normalised inputs
    sq = np.square(v)
    s = np.sqrt((sq[..., 1] + sq[..., 2] + sq[..., 3]) / (sq[..., 0] + sq[..., 1] + sq[..., 2] + sq[..., 3]))
    return 2.0 * np.arcsin(np.minimum(1.0, s))


def axis_angle_quat(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """``[..., 4]`` rotations by ``angle`` about unit ``axis`` ``[..., 3]``."""
    half = 0.5 * np.asarray(angle)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def near_quat(rng: np.random.Generator, q: np.ndarray, angle_range: tuple[float, float]) -> np.ndarray:
    """``q`` ``[4]`` turned by an angle ``U(angle_range)`` about a uniformly random axis (the
    rotation error to ``q`` of the result is that angle)."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    out = quat_mul(axis_angle_quat(axis, rng.uniform(*angle_range)), q)
    return out * (1.0 if out[0] >= 0 else -1.0)


def random_quat(rng: np.random.Generator, n: int) -> np.ndarray:
    """``[n, 4]`` orientations uniform on SO(3) (normalised Gaussian 4-vectors), w >= 0."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    return q


# ------------------------------------------------------------------------------------------------
# Reward, success, termination.


def goal_errors(obj_pos: np.ndarray, obj_quat: np.ndarray, goal_pos: np.ndarray, goal_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(pos_error [N], rot_error [N])``."""
    return np.linalg.norm(obj_pos - goal_pos, axis=-1), rotation_error(obj_quat, goal_quat)


def is_dropped(cfg: TaskConfig, obj_pos: np.ndarray, pos_error: np.ndarray, palm_z: float) -> np.ndarray:
    """Object too far from the target or too low under the palm surface."""
    return (pos_error >= cfg.fall_distance) | (obj_pos[..., 2] < palm_z - cfg.drop_below_palm)


def is_success(cfg: TaskConfig, pos_error: np.ndarray, rot_error: np.ndarray, dropped: np.ndarray) -> np.ndarray:
    """The goal is reached: rotation within tolerance (and position, when a position tolerance is
    set), and not dropped."""
    ok = (rot_error < cfg.success_tolerance) & ~dropped
    if cfg.position_tolerance > 0:
        ok &= pos_error < cfg.position_tolerance
    return ok


def reward_terms(
    cfg: TaskConfig,
    pos_error: np.ndarray,
    rot_error: np.ndarray,
    actions: np.ndarray,
    goal_reached: np.ndarray,
    dropped: np.ndarray,
    timed_out: np.ndarray,
) -> dict[str, np.ndarray]:
    """Each term of ``R = -alpha d - beta r - gamma |a|^2 + S - F`` (plus IGE's timeout penalty),
    already scaled, ``float32[N]`` each. They sum to the reward."""
    if cfg.rot_reward_form == "linear":
        rot = -cfg.rot_reward_scale * rot_error
    else:
        rot = cfg.rot_reward_scale / (np.abs(rot_error) + cfg.rot_eps)
    terms = {
        "distance": -cfg.dist_reward_scale * pos_error,
        "rotation": rot,
        "action": -cfg.action_penalty_scale * np.sum(np.square(actions), axis=-1),
        "success": cfg.success_bonus * goal_reached.astype(np.float64),
        "fall": -cfg.fall_penalty * dropped.astype(np.float64),
        "timeout": -cfg.timeout_penalty * timed_out.astype(np.float64),
    }
    return {k: v.astype(np.float32) for k, v in terms.items()}


def total_reward(terms: dict[str, np.ndarray]) -> np.ndarray:
    out = np.zeros_like(next(iter(terms.values())))
    for v in terms.values():
        out = out + v
    return out.astype(np.float32)


# ------------------------------------------------------------------------------------------------
# Observation layout.


def base_layout(obs_space: str) -> list[tuple[str, int]]:
    """Named blocks of the base observation, in order."""
    if obs_space == "openai":
        return [("fingertip_pos", 15), ("object_pos", 3), ("relative_quat", 4), ("last_action", 20)]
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
    ("region_wrench", 6 * 19),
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
