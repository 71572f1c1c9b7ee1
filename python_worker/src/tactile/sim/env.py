"""The batched tactile Shadow Hand environment (``tactile.sim.batch.BatchEnv``).

``TactileBatchEnv`` is ``num_envs`` environments sharing one ``MjModel``, each with its own
randomised parameters (``tactile.sim.randomize.WorldParams``), stepped in one call with
``actions[N, 20]``. Its physics is a part, not a subclass: a ``tactile.sim.physics.Physics`` (MuJoCo's
C engine or MuJoCo Warp, picked by ``task.physics`` in ``tactile.sim.factory.make_batch_env``), which
the task logic here never asks about. Per-step work outside the physics is vectorised across
environments with indices resolved once by name. Finished environments auto-reset in the same step.
The Gymnasium faces are in ``tactile.sim.gym_wrappers``.

``frame(index)`` returns, for recorders: ``time`` (sim s since episode start), ``step``,
``joint_names``, ``qpos`` (hand joints), ``ctrl`` (20), ``object_pos``, ``object_quat`` (wxyz),
``target_pos``, ``target_quat``, ``region_names`` (19), ``active`` (bool[19]), ``region_wrench``
(float[19, 6], all regions, without noise), ``region_sensed`` (float[19, 6]: each active region's
reading as the policy received it, after latency, noise, encoding, saturation and quantisation and
before the observation scales; 0 on inactive regions), ``tactile_encoding``, ``region_pos`` ([19, 3] world), ``region_quat``
([19, 4] wxyz), ``body_names`` (hand bodies), ``body_pos`` ([B, 3]), ``body_quat`` ([B, 4]),
``object_shape``, ``object_size``.
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np

from tactile.shared import core, quat
from tactile.shared.settings import not_a_choice
from tactile.shared.xp import Array, astype, flatnonzero, ns, put_rows, to_host, zeros_as
from tactile.shared.xp import copy as xcopy
from tactile.sim import constants as C
from tactile.sim import task as T
from tactile.sim.batch import StepResult
from tactile.sim.physics import ALL, Physics, PhysicsLoader, PhysicsSetup, StepInputs
from tactile.sim.randomize import EpisodeParams, ModelRandomizer, WorldParams
from tactile.sim.scene import ObjectSpec, build_scene, shape_inertia
from tactile.sim.sensors import RegionLayout, TouchReader, add_noise, normal_axes, sense

STATE_VERSION = 3

TASK_ARRAYS = (
    "targets", "ctrl_targets", "smoothed_action", "last_action", "action_offset", "ft_offset", "obj_offset",
    "goal_pos", "goal_quat", "successes", "goal_steps", "episode_steps", "push_force", "wrench",
    "prev_rot_err", "prev_pos_err",
)  # fmt: skip
"""The task's per-env arrays that a checkpoint holds (host copies, whatever the namespace)."""


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ValueError(f"`{name}` not found in the scene")
    return i


class TactileBatchEnv:
    """A batch of in-hand manipulation environments with 19 tactile regions (see module doc);
    ``physics`` builds the worlds' physics (``tactile.sim.factory.physics_loader``)."""

    def __init__(
        self,
        object_spec: dict[str, Any] | ObjectSpec,
        regions: list[str],
        tactile_slots: int,
        num_envs: int,
        seed: int,
        task: T.TaskConfig | dict[str, Any] | None = None,
        *,
        physics: PhysicsLoader,
    ) -> None:
        self.cfg = task if isinstance(task, T.TaskConfig) else T.TaskConfig.from_overrides(task)
        self.obj = object_spec if isinstance(object_spec, ObjectSpec) else ObjectSpec.from_dict(object_spec)
        self.active_names = core.resolve_regions(list(regions))
        if tactile_slots < len(self.active_names):
            raise ValueError(f"tactile_slots={tactile_slots} is fewer than the {len(self.active_names)} active regions")
        if num_envs < 1:
            raise ValueError("num_envs must be at least 1")
        self.num_envs = int(num_envs)
        self.tactile_slots = int(tactile_slots)
        self.action_dim = C.NUM_ACTIONS
        self.obs_layout = T.obs_layout(self.cfg.obs_space, self.tactile_slots)
        self.obs_dim = T.obs_dim(self.cfg.obs_space, self.tactile_slots)
        self.base_dim = self.obs_dim - 6 * self.tactile_slots
        self.state_layout = T.STATE_LAYOUT
        self.state_dim = T.state_dim()

        model, self._xml = build_scene(self.obj, object_sensors=self.cfg.touch == "object_native", timestep=self.cfg.physics_dt, integrator=self.cfg.integrator)
        self.substeps = self.cfg.substeps(model.opt.timestep)
        self.goal_timeout_steps = self.cfg.goal_timeout_steps()
        self._resolve(model)
        centre_inertia = shape_inertia(self.obj)
        self.model = model
        """One model shared by every world; each world's randomised parameters live in ``worlds``."""
        self.randomizer = ModelRandomizer(model, centre_inertia, np.asarray(self.obj.com_offset))
        self.worlds = WorldParams(model, self.num_envs)
        self.physics: Physics = physics(
            PhysicsSetup(
                model=model,
                num_envs=self.num_envs,
                worlds=self.worlds,
                reader=TouchReader(self.layout, self.cfg.touch),
                substeps=self.substeps,
                average_touch=bool(self.cfg.tactile_average),
                device_name=self.cfg.device,
                object_body=self.obj_body,
                target_mocap=self.target_mocap,
            )
        )
        self._scratch = mujoco.MjData(model)
        """``mj_setConst`` runs on it (it clobbers the data it is given)."""
        self._geometry(model)

        n = self.num_envs
        self.params: list[EpisodeParams] = [self.randomizer.nominal() for _ in range(n)]
        # The task's per-env state, in the physics' namespace (numpy on the C engine, torch on a Warp
        # device): what the per-step logic reads and writes, so that it never leaves the device.
        z = self.physics.zeros
        self._push_prob = z((n,))
        self._mass = z((n,))
        """Each world's push probability and object mass (its episode's ``params``, set with them)."""
        self.targets = z((n, C.NUM_ACTIONS))
        """The commanded joint targets: where the policy's actions have put them."""
        self.ctrl_targets = z((n, C.NUM_ACTIONS))
        """The joint targets the actuators get this step: the commanded ones with the action noise
        (``action_noise_mode = "target"``; the same as ``targets`` under ``"integrated"``)."""
        self.smoothed_action = z((n, C.NUM_ACTIONS))
        self.last_action = z((n, C.NUM_ACTIONS))
        self.action_offset = z((n, C.NUM_ACTIONS))
        self.ft_offset = z((n, 15))
        self.obj_offset = z((n, 3))
        self.goal_pos = z((n, 3))
        self.goal_quat = self.physics.asarray(np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))
        self.prev_rot_err = z((n,))
        """Rotation error to the current goal after the last step (the progress reward's baseline)."""
        self.prev_pos_err = z((n,))
        """Position error to the current goal after the last step (the same for the distance)."""
        self.successes = z((n,), "int64")
        self.goal_steps = z((n,), "int64")
        self.episode_steps = z((n,), "int64")
        self.push_force = z((n, 3))
        self.wrench = z((n, core.NUM_REGIONS, 6))
        self.latency = int(self.cfg.tactile_latency)
        """Control steps between a reading and the observation that holds it (``task.tactile_latency``)."""
        self._history = z((self.latency, n, core.NUM_REGIONS, 6))
        """The last ``latency`` readings of every env, a ring: ``_history[_head]`` is the oldest."""
        self._head = 0
        self._seen = self.wrench
        """The wrenches the observation holds: ``wrench`` of ``latency`` steps ago (``wrench`` itself
        without latency)."""
        self.sensed = z((n, core.NUM_REGIONS, 6))
        """What each active region's sensor delivered to the last observation of every env, in
        physical units before the observation scales (N and N m; ``binary`` 0 or 1; the slots its
        encoding leaves unused 0): after the latency, the noise, the encoding, the saturation and
        the quantisation (``_observe``). Inactive regions stay 0."""
        self.reset(seed)

    # --------------------------------------------------------------------------------------------
    # Construction helpers.

    def _resolve(self, m: mujoco.MjModel) -> None:
        """Every index used per step, resolved once by MJCF name."""
        J, B = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY
        self.layout = RegionLayout.from_model(m)
        self.region_names = core.region_names()
        self.active_idx = np.array([self.region_names.index(r) for r in self.active_names], dtype=np.int64)
        self.active_mask = np.zeros(core.NUM_REGIONS, dtype=bool)
        self.active_mask[self.active_idx] = True
        self.active_axes = normal_axes(self.active_names)
        """Site axis of each active region's inward normal (the ``normal`` encoding)."""
        obj_joint = _id(m, J, C.OBJECT_JOINT)
        self.obj_qadr = int(m.jnt_qposadr[obj_joint])
        self.obj_dadr = int(m.jnt_dofadr[obj_joint])
        self.obj_body = _id(m, B, C.OBJECT_BODY)
        self.target_mocap = int(m.body_mocapid[_id(m, B, C.TARGET_BODY)])
        if self.target_mocap < 0:
            raise ValueError("target body is not a mocap body")
        self.fingertip_ids = np.array([_id(m, B, b) for b in C.FINGERTIP_BODIES])
        S = mujoco.mjtObj.mjOBJ_SITE
        points = self.cfg.position_points
        if points == "fingertips":
            self.point_source, self.point_ids = "body", self.fingertip_ids
        elif points == "tip_sites":
            self.point_source, self.point_ids = "site", np.array([_id(m, S, s) for s in C.FINGERTIP_SITES])
        else:
            rows = core.position_rows()
            if points not in rows:
                raise not_a_choice("task", "position_points", points)
            self.point_source = "site"
            self.point_ids = np.array([_id(m, S, core.region(r).site_name) for r in rows[points]])
        """What the position block observes (``task.position_points``): body origins or site centres."""
        hand_joints = [j for j in range(m.njnt) if m.joint(j).name.startswith(C.HAND_PREFIX)]
        self.joint_names = [m.joint(j).name for j in hand_joints]
        self.hand_qadr = np.array([m.jnt_qposadr[j] for j in hand_joints])
        self.hand_dadr = np.array([m.jnt_dofadr[j] for j in hand_joints])
        self.hand_range = np.array([m.jnt_range[j] for j in hand_joints])
        self.body_ids = np.array([b for b in range(m.nbody) if m.body(b).name.startswith(C.HAND_PREFIX)])
        self.body_names = [m.body(b).name for b in self.body_ids]
        if m.nu != C.NUM_ACTIONS:
            raise ValueError(f"expected {C.NUM_ACTIONS} actuators, the model has {m.nu}")
        self.ctrl_lo = m.actuator_ctrlrange[:, 0].copy()
        self.ctrl_hi = m.actuator_ctrlrange[:, 1].copy()
        # Actuated joint of each actuator (position actuators on joints), as a hand-joint index.
        self.act_joint = np.array([hand_joints.index(int(m.actuator_trnid[a, 0])) for a in range(m.nu)])
        # Coupled (unactuated) joints: the DIP joints J0 follow J1 through a limited fixed tendon.
        self.coupled: list[tuple[int, int, float]] = []
        actuated = set(self.act_joint.tolist())
        for k, j in enumerate(hand_joints):
            if k in actuated:
                continue
            for t in range(m.ntendon):
                adr, num = m.tendon_adr[t], m.tendon_num[t]
                if num != 2 or not m.tendon_limited[t]:
                    continue
                objs = [int(m.wrap_objid[adr + w]) for w in range(2)]
                if j in objs:
                    other = objs[1 - objs.index(j)]
                    cj = m.wrap_prm[adr + objs.index(j)]
                    co = m.wrap_prm[adr + objs.index(other)]
                    self.coupled.append((k, hand_joints.index(other), float(-co / cj)))
                    break

    def _geometry(self, m: mujoco.MjModel) -> None:
        """Palm surface height, spawn and goal centres (from the model at its default pose)."""
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, "robot0:C_palm0")
        R = d.geom_xmat[g].reshape(3, 3)
        self.palm_z = float(d.geom_xpos[g, 2] + np.abs(R[2]) @ m.geom_size[g])
        size = np.array(self.obj.size)
        if self.obj.shape == "sphere":
            bound, rest = size[0], size[0]
        elif self.obj.shape == "ellipsoid":
            bound, rest = size.max(), size.min()
        elif self.obj.shape == "box":
            bound, rest = float(np.linalg.norm(size)), size.min()
        else:
            raise ValueError(f"object shape `{self.obj.shape}` is not one of {', '.join(core.object_shapes())}")
        xy = m.body_pos[self.obj_body, :2]
        self.spawn_pos = np.array([xy[0], xy[1], self.palm_z + bound + self.cfg.spawn_clearance])
        self.goal_centre = np.array([xy[0], xy[1], self.palm_z + rest])
        self.obs_origin = self.goal_centre.copy()
        """Positions in the observation are relative to this point (nominal resting position)."""
        self._origin15 = np.tile(self.obs_origin, 5)
        x = self.physics.asarray
        self._origin_x, self._origin15_x = x(self.obs_origin), x(self._origin15)
        self._ctrl_lo_x, self._ctrl_hi_x = x(self.ctrl_lo), x(self.ctrl_hi)
        box = self.cfg.goal_pos_range if self.cfg.goal_pos_range is not None else self.obj.hold_region
        self._goal_lo = np.array([r[0] for r in box])
        self._goal_hi = np.array([r[1] for r in box])
        self.rest_pose = np.zeros(len(self.joint_names))
        """The open hand at reset: 0 but for the four MCP flexions (``hand_mcp_flex``)."""
        for j in C.MCP_FLEX_JOINTS:
            self.rest_pose[self.joint_names.index(j)] = self.cfg.hand_mcp_flex

    # --------------------------------------------------------------------------------------------
    # Reset.

    def world(self, i: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The shared model holding world ``i``'s parameters, and a host ``MjData`` of world ``i``."""
        return self.physics.world(i)

    def _set_params(self, i: int, p: EpisodeParams) -> None:
        """Make ``p`` world ``i``'s parameters (the shared model then holds them)."""
        self.params[i] = p
        self.randomizer.apply(self.model, self._scratch, p)
        self.worlds.store(i)
        self.physics.params_changed(i)

    def _draw_goal(self, obj_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """A new goal for an object at orientation ``obj_quat`` (host draws from the batch's
        generator): ``(position, orientation, rotation error to it now)``."""
        rng, cfg = self.rng, self.cfg
        pos = self.goal_centre + rng.uniform(self._goal_lo, self._goal_hi)
        q = np.asarray(obj_quat, dtype=np.float64)
        if cfg.goal_rotation == "near":
            goal = quat.near(rng, q / np.linalg.norm(q), cfg.goal_angle_range)
        elif cfg.goal_rotation == "axis":
            axis = np.asarray(cfg.goal_axis, float)
            goal = quat.about(rng, q / np.linalg.norm(q), axis / np.linalg.norm(axis), cfg.goal_angle_range)
        elif cfg.goal_rotation == "uniform":
            goal = quat.uniform(rng, 1)[0]
        else:
            raise not_a_choice("task", "goal_rotation", cfg.goal_rotation)
        return pos, goal, float(quat.angle_between(q, goal))

    def _new_goals(self, idx: np.ndarray) -> None:
        """New goals for the worlds ``idx`` (host indices) from their object orientations now."""
        q = self.obj_qadr
        rows = to_host(self.physics.qpos[idx])
        obj_pos, obj_quat = rows[:, q : q + 3], rows[:, q + 3 : q + 7]
        drawn = [self._draw_goal(obj_quat[j]) for j in range(len(idx))]
        goal_pos = np.array([d[0] for d in drawn])
        put_rows(self.goal_pos, idx, goal_pos)
        put_rows(self.goal_quat, idx, np.array([d[1] for d in drawn]))
        put_rows(self.prev_rot_err, idx, np.array([d[2] for d in drawn]))
        put_rows(self.prev_pos_err, idx, np.linalg.norm(obj_pos - goal_pos, axis=-1))
        self.physics.write_goals(idx, self.goal_pos, self.goal_quat)

    def _reset_many(self, idx: np.ndarray) -> None:
        """Start new episodes in the worlds ``idx`` (host indices): world by world, the parameters,
        the start pose, the goal and the correlated noise are drawn on the host from the batch's
        generator, in index order; then each task array gets its rows in one write."""
        cfg, rng, k = self.cfg, self.rng, len(idx)
        lo, hi = self.hand_range[:, 0], self.hand_range[:, 1]
        targets = np.zeros((k, C.NUM_ACTIONS))
        action_offset = np.zeros((k, C.NUM_ACTIONS))
        ft_offset, obj_offset = np.zeros((k, 15)), np.zeros((k, 3))
        goal_pos, goal_quat, prev_err, prev_pos = np.zeros((k, 3)), np.zeros((k, 4)), np.zeros(k), np.zeros(k)
        for j, i in enumerate(idx.tolist()):
            self._set_params(i, self.randomizer.sample(cfg, rng))
            q = np.clip(self.rest_pose + cfg.hand_pose_noise * rng.uniform(lo, hi), lo, hi)
            for c, other, ratio in self.coupled:
                q[c] = np.clip(ratio * q[other], lo[c], hi[c])
            pos = self.spawn_pos + rng.uniform(-cfg.object_pos_noise, cfg.object_pos_noise, 3)
            q0 = quat.uniform(rng, 1)[0] if cfg.random_object_rotation else np.array([1.0, 0, 0, 0])
            targets[j] = np.clip(q[self.act_joint], self.ctrl_lo, self.ctrl_hi)
            self._reset_world(i, q, pos, q0, targets[j])
            goal_pos[j], goal_quat[j], prev_err[j] = self._draw_goal(q0)
            prev_pos[j] = float(np.linalg.norm(pos - goal_pos[j]))
            if cfg.action_noise:
                action_offset[j] = rng.normal(0.0, cfg.action_noise_corr_std, C.NUM_ACTIONS)
            if cfg.obs_noise:
                ft_offset[j] = rng.normal(0.0, cfg.fingertip_noise_corr_std, 15)
                obj_offset[j] = rng.normal(0.0, cfg.object_pos_noise_corr_std, 3)
        rows: dict[str, np.ndarray | float] = {
            "targets": targets, "ctrl_targets": targets, "goal_pos": goal_pos, "goal_quat": goal_quat,
            "prev_rot_err": prev_err, "prev_pos_err": prev_pos,
            "action_offset": action_offset, "ft_offset": ft_offset, "obj_offset": obj_offset,
            "smoothed_action": 0.0, "last_action": 0.0, "push_force": 0.0, "successes": 0, "goal_steps": 0, "episode_steps": 0,
        }  # fmt: skip
        rows.update(self._param_rows(idx))
        for name, value in rows.items():
            dst = getattr(self, name)
            put_rows(dst, idx, np.broadcast_to(value, (k, *dst.shape[1:])).copy())
        self.physics.write_goals(idx, self.goal_pos, self.goal_quat)

    def _param_rows(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """The rows of the task arrays that the worlds' episode parameters (``params``) set."""
        return {"_push_prob": np.array([self.params[i].push_prob for i in idx]), "_mass": np.array([self.params[i].mass for i in idx])}

    def _reset_world(self, i: int, hand_q: np.ndarray, obj_pos: np.ndarray, obj_quat: np.ndarray, ctrl: np.ndarray) -> None:
        """Put world ``i`` at the start of an episode: physics reset, the hand at ``hand_q``, the
        object at ``obj_pos``/``obj_quat``, the controls at ``ctrl`` (its parameters are set)."""
        q = self.model.qpos0.copy()
        q[self.hand_qadr] = hand_q
        q[self.obj_qadr : self.obj_qadr + 3] = obj_pos
        q[self.obj_qadr + 3 : self.obj_qadr + 7] = obj_quat
        self.physics.reset_world(i, q, ctrl)

    def _inputs(self) -> StepInputs:
        return StepInputs(self.ctrl_targets, self.push_force, self.goal_pos, self.goal_quat)

    def _finish_resets(self, idx: np.ndarray) -> None:
        """The derived quantities (kinematics, sensors) of the worlds ``idx`` just reset."""
        self.physics.finish_resets(idx, self._inputs())

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Reset every environment (in index order); ``seed`` re-seeds the batch's generator."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.draws = self.physics.draws(self.rng, seed)
        everyone = np.arange(self.num_envs)
        self._reset_many(everyone)
        self._finish_resets(everyone)
        self.wrench = self._read_wrench(ALL)
        self._restart_history(self.physics.index(everyone))
        return self._observe(ALL)

    # --------------------------------------------------------------------------------------------
    # Stepping.

    def _read_wrench(self, idx: Any) -> Array:
        """``[len(idx), 19, 6]`` region wrenches of the environments ``idx`` (``ALL`` or indices) now."""
        return self.physics.region_wrench(idx)

    def _restart_history(self, rows: Any) -> None:
        """The delayed readings of the envs ``rows`` (just reset) start as their first reading: a
        sensor with latency reports the episode's first reading until its own has come through."""
        if self.latency == 0:
            self._seen = self.wrench
            return
        if self._seen is self.wrench or tuple(self._seen.shape) != tuple(self.wrench.shape):
            self._seen = xcopy(self.wrench)
        self._history[:, rows] = self.wrench[rows]
        self._seen[rows] = self.wrench[rows]

    def _delay(self) -> None:
        """The new readings into the ring; the observation gets those of ``latency`` steps ago."""
        if self.latency == 0:
            self._seen = self.wrench
            return
        self._seen = xcopy(self._history[self._head])
        self._history[self._head] = self.wrench
        self._head = (self._head + 1) % self.latency

    def _observe(self, idx: Any) -> Array:
        """Observations ``float32[len(idx), obs_dim]`` of the environments ``idx`` (``ALL`` or
        indices), with noise."""
        cfg = self.cfg
        P = self.physics
        qpos = P.qpos[idx]
        n = qpos.shape[0]
        o = self._origin_x
        points = P.xpos if self.point_source == "body" else P.site_xpos
        ft = points[idx][:, self.point_ids].reshape(n, 15) - self._origin15_x
        obj_pos = qpos[:, self.obj_qadr : self.obj_qadr + 3] - o
        obj_quat = qpos[:, self.obj_qadr + 3 : self.obj_qadr + 7]
        if cfg.obs_noise:
            ft = ft + self.ft_offset[idx] + self.draws.normal(cfg.fingertip_noise_std, (n, 15))
            obj_pos = obj_pos + self.obj_offset[idx] + self.draws.normal(cfg.object_pos_noise_std, (n, 3))
        goal_pos = self.goal_pos[idx] - o
        rel = quat.relative(obj_quat, self.goal_quat[idx])
        blocks = {
            "fingertip_pos": ft,
            "object_pos": obj_pos,
            "object_quat": obj_quat,
            "target_pos": goal_pos,
            "object_minus_target": obj_pos - goal_pos,
            "relative_quat": rel,
            "last_action": self.last_action[idx],
        }
        if cfg.obs_space == "study_joints":
            blocks["joint_pos"] = qpos[:, self.hand_qadr]
            blocks["joint_vel"] = P.qvel[idx][:, self.hand_dadr] * cfg.joint_vel_scale
        obs = zeros_as(qpos, (n, self.obs_dim), "float32")
        col = 0
        for name, width in self.obs_layout[: len(self.obs_layout) - self.tactile_slots]:
            obs[:, col : col + width] = blocks[name]
            col += width
        k = len(self.active_idx)
        if k:
            # The sensing model: the transducer's noise, then what it reports, then the ADC's range
            # and resolution (docs/environment.md, "Sensing models"); the reading of `latency` steps ago.
            tac = self._seen[idx][:, self.active_idx]
            add_noise(tac, self.draws, cfg.tactile_noise_force, cfg.tactile_noise_torque)
            tac = sense(tac, cfg.tactile_encoding, self.active_axes, cfg.tactile_threshold, cfg.tactile_range, cfg.tactile_resolution)
            # What the sensors delivered, kept before the scales (which work in place on `tac`).
            sensed = self.sensed[idx]
            sensed[:, self.active_idx] = tac
            self.sensed[idx] = sensed
            if cfg.tactile_encoding != "binary":
                tac[..., 0:3] *= cfg.tactile_force_scale
                tac[..., 3:6] *= cfg.tactile_torque_scale
            obs[:, col : col + 6 * k] = tac.reshape(n, 6 * k)
        if cfg.clip_obs > 0:
            obs = obs.clip(-cfg.clip_obs, cfg.clip_obs)
        return obs

    def privileged_state(self) -> Array:
        """The critic's input ``float32[N, state_dim]`` now (``tactile.sim.task.STATE_LAYOUT``): clean
        (no observation noise), and the same for every configuration of a sweep (all 19 regions)."""
        cfg, n, o = self.cfg, self.num_envs, self._origin_x
        qpos, qvel = self.physics.qpos, self.physics.qvel
        q = self.obj_qadr
        obj_pos = qpos[:, q : q + 3] - o
        obj_quat = qpos[:, q + 3 : q + 7]
        goal_pos = self.goal_pos - o
        wrench = xcopy(self.wrench)
        wrench[..., 0:3] *= cfg.tactile_force_scale
        wrench[..., 3:6] *= cfg.tactile_torque_scale
        blocks = {
            "joint_pos": qpos[:, self.hand_qadr],
            "joint_vel": qvel[:, self.hand_dadr] * cfg.joint_vel_scale,
            "object_pos": obj_pos,
            "object_quat": obj_quat,
            "object_linvel": qvel[:, self.obj_dadr : self.obj_dadr + 3],
            "object_angvel": qvel[:, self.obj_dadr + 3 : self.obj_dadr + 6] * cfg.joint_vel_scale,
            "target_pos": goal_pos,
            "target_quat": self.goal_quat,
            "object_minus_target": obj_pos - goal_pos,
            "relative_quat": quat.relative(obj_quat, self.goal_quat),
            "fingertip_pos": self.physics.xpos[:, self.fingertip_ids].reshape(n, 15) - self._origin15_x,
            "last_action": self.last_action,
            "region_wrench": wrench.reshape(n, 6 * core.NUM_REGIONS),
        }
        out = astype(ns(qpos).concatenate([blocks[name] for name, _ in self.state_layout], axis=1), "float32")
        if cfg.clip_obs > 0:
            out = out.clip(-cfg.clip_obs, cfg.clip_obs)
        return out

    def step(self, actions: np.ndarray) -> StepResult:
        """One control step of every environment (see ``tactile.sim.batch``): the actions applied,
        the physics stepped, then the task's logic and the auto-reset of finished episodes."""
        a = self._apply_actions(actions)
        self._simulate()
        self.episode_steps += 1
        return self._advance_task(a)

    def _apply_actions(self, actions: Any) -> Array:
        """Noise, clipping and smoothing of the actions, the new joint targets, the random pushes;
        returns the policy's actions as the task applied them (clipped and smoothed; the action
        noise is in them under ``action_noise_mode = "integrated"``, in ``ctrl_targets`` only under
        ``"target"``)."""
        cfg, n, dr = self.cfg, self.num_envs, self.draws
        a = self.physics.actions(actions)
        if tuple(a.shape) != (n, C.NUM_ACTIONS):
            raise ValueError(f"actions must have shape ({n}, {C.NUM_ACTIONS}), got {tuple(a.shape)}")
        if not bool(ns(a).isfinite(a).all()):
            raise ValueError("actions contain NaN or inf")
        noise = None
        if cfg.action_noise:
            draw = dr.normal(cfg.action_noise_std, tuple(a.shape))
            if cfg.action_noise_mode == "integrated":
                a = a + self.action_offset + draw
            else:
                noise = self.action_offset + draw
        a = a.clip(-1.0, 1.0)
        if cfg.action_ema < 1.0:
            a = cfg.action_ema * a + (1.0 - cfg.action_ema) * self.smoothed_action
        self.smoothed_action = a
        self.last_action = xcopy(a)
        lo, hi = self._ctrl_lo_x, self._ctrl_hi_x
        self.targets = ns(a).clip(self.targets + cfg.action_scale * a, lo, hi)
        if noise is None:
            self.ctrl_targets = self.targets
        else:  # the noise perturbs this step's applied targets only; it does not accumulate
            self.ctrl_targets = ns(a).clip(self.targets + cfg.action_scale * noise, lo, hi)
        if cfg.random_forces:
            self.push_force *= cfg.force_decay ** (cfg.control_dt / cfg.force_decay_interval)
            new = dr.random(n) < self._push_prob
            kicks = dr.normal(1.0, (n, 3))
            self.push_force[new] = kicks[new] * self._mass[new, None] * cfg.force_scale
        return a

    def _simulate(self) -> None:
        """The physics of one control step, then the region wrenches."""
        self.wrench = self.physics.step(self._inputs())
        self._delay()

    def _advance_task(self, a: Array) -> StepResult:
        """Errors, success, drops and timeouts, the reward terms, new goals, and the same-step
        auto-reset of finished episodes (vectorised in the task's namespace; the draws of new goals
        and episodes on the host, world by world)."""
        cfg = self.cfg
        qpos = self.physics.qpos
        obj_pos = qpos[:, self.obj_qadr : self.obj_qadr + 3]
        obj_quat = qpos[:, self.obj_qadr + 3 : self.obj_qadr + 7]
        pos_err, rot_err = T.goal_errors(obj_pos, obj_quat, self.goal_pos, self.goal_quat)
        dropped = T.is_dropped(cfg, obj_pos, pos_err, self.palm_z)
        reached = T.is_success(cfg, pos_err, rot_err, dropped)
        timed_out = (self.goal_steps + 1 >= self.goal_timeout_steps) & ~reached & ~dropped
        terms = T.reward_terms(cfg, pos_err, rot_err, self.prev_pos_err, self.prev_rot_err, a, reached, dropped, timed_out)
        reward = T.total_reward(terms)
        self.prev_rot_err[:] = rot_err
        self.prev_pos_err[:] = pos_err
        self.successes += reached
        self.goal_steps += 1
        self.goal_steps[reached] = 0
        reached_idx = flatnonzero(reached)
        if len(reached_idx):
            self._new_goals(reached_idx)
        max_hit = (self.successes >= cfg.max_consecutive_successes) if cfg.max_consecutive_successes > 0 else zeros_as(reached, (self.num_envs,), "bool")
        terminated = dropped | max_hit
        truncated = timed_out & ~terminated
        done = terminated | truncated
        successes = xcopy(self.successes)
        episode_length = xcopy(self.episode_steps)
        obs = self._observe(ALL)
        final_obs = xcopy(obs)
        done_idx = flatnonzero(done)
        if len(done_idx):
            self._reset_many(done_idx)
            self._finish_resets(done_idx)
            rows = self.physics.index(done_idx)
            self.wrench[rows] = self._read_wrench(rows)
            self._restart_history(rows)
            obs[rows] = self._observe(rows)
        return StepResult(
            obs=obs,
            reward=reward,
            terminated=terminated,
            truncated=truncated,
            reward_terms=terms,
            successes=successes,
            goal_reached=reached,
            dropped=dropped,
            rot_error=astype(rot_err, "float32"),
            pos_error=astype(pos_err, "float32"),
            extras={"final_obs": final_obs, "done": done, "episode_length": episode_length},
        )

    # --------------------------------------------------------------------------------------------
    # State.

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue bit-identically (picklable: arrays, dicts, numbers)."""
        return {
            "version": STATE_VERSION,
            "num_envs": self.num_envs,
            "obs_dim": self.obs_dim,
            "physics": self.physics.get_state(),
            "params": [p.as_dict() for p in self.params],
            **{key: np.array(to_host(getattr(self, key)), copy=True) for key in TASK_ARRAYS},
            "rng": copy.deepcopy(self.rng.bit_generator.state),
            "draws": self.draws.get_state(),
            **self._history_state(),
        }

    def _history_state(self) -> dict[str, Any]:
        """The delayed readings (only with ``tactile_latency``): the ring oldest first, and what the
        observation holds now."""
        if self.latency == 0:
            return {}
        order = [(self._head + j) % self.latency for j in range(self.latency)]
        return {"tactile_history": np.array(to_host(self._history[order]), copy=True), "tactile_seen": np.array(to_host(self._seen), copy=True)}

    def set_state(self, state: dict[str, Any]) -> None:
        """Continue from ``get_state``'s output (same object, regions, slots, num_envs and task)."""
        if state.get("version") != STATE_VERSION:
            raise ValueError(f"state version {state.get('version')} is not {STATE_VERSION}")
        if state["num_envs"] != self.num_envs or state["obs_dim"] != self.obs_dim:
            raise ValueError("state was saved from a batch with a different num_envs or obs_dim")
        for i in range(self.num_envs):
            self._set_params(i, EpisodeParams.from_dict(state["params"][i]))
        self.physics.set_state(np.asarray(state["physics"], dtype=np.float64))
        for key in TASK_ARRAYS:
            setattr(self, key, self.physics.asarray(np.array(state[key], copy=True)))
        everyone = np.arange(self.num_envs)
        for name, value in self._param_rows(everyone).items():
            put_rows(getattr(self, name), everyone, value)
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = copy.deepcopy(state["rng"])
        self.draws = self.physics.draws(self.rng, 0)
        if state.get("draws") is not None:
            self.draws.set_state(state["draws"])
        if self.latency:
            if "tactile_history" not in state:
                raise ValueError("state was saved without tactile latency; this batch has task.tactile_latency > 0")
            self._history = self.physics.asarray(np.array(state["tactile_history"], copy=True))
            self._seen = self.physics.asarray(np.array(state["tactile_seen"], copy=True))
            self._head = 0
        else:
            self._seen = self.wrench

    # --------------------------------------------------------------------------------------------
    # Recording.

    def frame(self, index: int) -> dict[str, Any]:
        """What a recorder needs of environment ``index`` now (keys in the module doc), and
        ``region_sensed`` (float[19, 6]: ``sensed``, the readings the last observation holds, in
        physical units before the observation scales; 0 for inactive regions) with the encoding
        that produced them, ``tactile_encoding``."""
        d = self.physics.frame_data(index)
        sids = self.layout.site_ids
        rq = np.zeros((core.NUM_REGIONS, 4))
        for k, s in enumerate(sids):
            mujoco.mju_mat2Quat(rq[k], d.site_xmat[s])
        q = self.obj_qadr
        return {
            "time": float(d.time),
            "step": int(self.episode_steps[index]),
            "joint_names": list(self.joint_names),
            "qpos": d.qpos[self.hand_qadr].copy(),
            "ctrl": d.ctrl.copy(),
            "object_pos": d.qpos[q : q + 3].copy(),
            "object_quat": d.qpos[q + 3 : q + 7].copy(),
            "target_pos": np.array(to_host(self.goal_pos[index]), dtype=np.float64),
            "target_quat": np.array(to_host(self.goal_quat[index]), dtype=np.float64),
            "region_names": list(self.region_names),
            "active": self.active_mask.copy(),
            "region_wrench": np.array(to_host(self.wrench[index]), dtype=np.float64),
            "region_sensed": np.array(to_host(self.sensed[index]), dtype=np.float64),
            "tactile_encoding": str(self.cfg.tactile_encoding),
            "region_pos": d.site_xpos[sids].copy(),
            "region_quat": rq,
            "body_names": list(self.body_names),
            "body_pos": d.xpos[self.body_ids].copy(),
            "body_quat": d.xquat[self.body_ids].copy(),
            "object_shape": self.obj.shape,
            "object_size": list(self.obj.size),
        }

    def scene_xml(self) -> str:
        return self._xml
