"""The worlds on MuJoCo's C engine (``task.physics = "mujoco"``): one ``MjData`` per world, stepped
one world at a time with the shared model holding that world's parameters; the task state in float64
numpy on the host. Bit-deterministic: a checkpoint resumes bit-identically.

After every step and reset the arrays the task reads (``qpos`` .. ``site_xmat``, ``[N, ...]``) are
gathered from each world's ``MjData`` (one copy per array per world).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from tactile.shared import core
from tactile.shared.xp import Array, Draws, to_host
from tactile.sim import constants as C
from tactile.sim.physics import ALL, PhysicsSetup, StepInputs
from tactile.sim.sensors import to_site_frame


class MujocoPhysics:
    """``tactile.sim.physics.Physics`` on MuJoCo's C engine (see the module doc)."""

    def __init__(self, setup: PhysicsSetup) -> None:
        m, n = setup.model, setup.num_envs
        self.setup = setup
        self.model, self.worlds, self.num_envs = m, setup.worlds, n
        self.datas = [mujoco.MjData(m) for _ in range(n)]
        self.qpos = np.zeros((n, m.nq))
        self.qvel = np.zeros((n, m.nv))
        self.xpos = np.zeros((n, m.nbody, 3))
        self.sensordata = np.zeros((n, m.nsensordata))
        self.site_xpos = np.zeros((n, m.nsite, 3))
        self.site_xmat = np.zeros((n, m.nsite, 9))

    # -- the task's namespace: float64 numpy on the host

    def zeros(self, shape: tuple[int, ...], dtype: str = "float64") -> Array:
        return np.zeros(shape, dtype=getattr(np, dtype))

    def asarray(self, a: np.ndarray) -> Array:
        return np.array(a, dtype=np.float64 if np.asarray(a).dtype.kind == "f" else np.asarray(a).dtype)

    def actions(self, actions: Any) -> Array:
        return np.asarray(to_host(actions), dtype=np.float64)

    def index(self, idx: np.ndarray) -> Any:
        return idx

    def draws(self, rng: np.random.Generator, seed: int) -> Draws:
        """The batch's own generator, in the order the task draws."""
        return Draws(rng)

    # -- resets

    def params_changed(self, i: int) -> None:
        """Nothing to copy: each world is stepped with ``worlds.load(i)``."""

    def write_goals(self, idx: np.ndarray, goal_pos: Array, goal_quat: Array) -> None:
        mocap = self.setup.target_mocap
        for i in idx.tolist():
            d = self.datas[i]
            d.mocap_pos[mocap] = goal_pos[i]
            d.mocap_quat[mocap] = goal_quat[i]

    def reset_world(self, i: int, qpos: np.ndarray, ctrl: np.ndarray) -> None:
        m, d = self.world(i)
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.ctrl[:] = ctrl

    def finish_resets(self, idx: np.ndarray, inputs: StepInputs) -> None:
        for i in idx.tolist():
            m, d = self.world(i)
            mujoco.mj_forward(m, d)
            self._gather(i)

    # -- stepping and sensing

    def step(self, inputs: StepInputs) -> Array:
        """World by world (the only per-env Python loop): controls and push set, ``substeps`` steps,
        the arrays gathered."""
        s = self.setup
        averaged = np.zeros((self.num_envs, core.NUM_REGIONS, 6)) if s.average_touch else None
        for i in range(self.num_envs):
            m, d = self.world(i)
            d.ctrl[:] = inputs.ctrl[i]
            d.xfrc_applied[s.object_body, 0:3] = inputs.push[i]
            if averaged is not None:
                averaged[i] = self._step_averaging(m, d)
            else:
                mujoco.mj_step(m, d, nstep=s.substeps)
            self._gather(i)
        return averaged if averaged is not None else self.region_wrench(ALL)

    def _step_averaging(self, m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
        """One world's control step one physics step at a time; its region wrenches averaged over
        the steps (``tactile_average``)."""
        k, touch, ids = self.setup.substeps, self.setup.reader, self.setup.reader.layout.site_ids
        if touch.from_contacts:
            total = np.zeros((core.NUM_REGIONS, 6))
            for _ in range(k):
                mujoco.mj_step(m, d)
                total += touch.contact_wrench(m, d)
            return total / k
        rows = touch.rows
        raw = np.empty((k, core.NUM_REGIONS, C.CONTACT_SENSOR_WIDTH))
        sx = np.empty((k, core.NUM_REGIONS, 3))
        sm = np.empty((k, core.NUM_REGIONS, 9))
        for j in range(k):
            mujoco.mj_step(m, d)
            raw[j], sx[j], sm[j] = d.sensordata[rows], d.site_xpos[ids], d.site_xmat[ids]
        return to_site_frame(raw, sx, sm, touch.sign).sum(axis=0) / k

    def region_wrench(self, idx: Any) -> Array:
        touch = self.setup.reader
        if touch.from_contacts:
            return np.stack([touch.contact_wrench(*self.world(int(i))) for i in np.arange(self.num_envs)[idx]])
        return touch.from_sensors(self.sensordata[idx], self.site_xpos[idx], self.site_xmat[idx])

    def _gather(self, i: int) -> None:
        d = self.datas[i]
        self.qpos[i] = d.qpos
        self.qvel[i] = d.qvel
        self.xpos[i] = d.xpos
        self.sensordata[i] = d.sensordata
        self.site_xpos[i] = d.site_xpos
        self.site_xmat[i] = d.site_xmat

    # -- checkpoints and frames

    def get_state(self) -> np.ndarray:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        phys = np.zeros((self.num_envs, mujoco.mj_stateSize(self.model, spec)))
        for i, d in enumerate(self.datas):
            mujoco.mj_getState(self.model, d, phys[i], spec)
        return phys

    def set_state(self, phys: np.ndarray) -> None:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        for i in range(self.num_envs):
            m, d = self.world(i)
            mujoco.mj_resetData(m, d)
            mujoco.mj_setState(m, d, phys[i], spec)
            mujoco.mj_forward(m, d)
            self._gather(i)

    def frame_data(self, i: int) -> mujoco.MjData:
        return self.datas[i]

    def world(self, i: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
        return self.worlds.load(i), self.datas[i]
