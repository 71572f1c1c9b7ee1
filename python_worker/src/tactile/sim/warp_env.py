"""The tactile batch environment on MuJoCo Warp (``task.physics = "warp"``).

``WarpBatchEnv`` is ``TactileBatchEnv`` with its physics moved onto a Warp device: the same compiled
scene (same XML, same hash) is put on the device once with ``mujoco_warp.put_model``, all worlds live
in one ``mujoco_warp.Data`` of ``nworld = num_envs``, and one control step is ``substeps`` calls of
``mujoco_warp.step`` for every world at once (captured as one CUDA graph on a GPU).

The task runs on the device too, with the base class's code: the task arrays (targets, goals,
counters, offsets, wrenches) are torch tensors on the Warp device, the physics arrays the task reads
(``qpos``, ``qvel``, ``xpos``, ``sensordata``, ``site_xpos``, ``site_xmat``) are zero-copy torch views
of the ``mujoco_warp.Data`` (``wp.to_torch``), and the per-step logic (actions, noise, observations,
rewards, terminations) is the same functions over the ``tactile.shared.xp`` namespace, in float32.
``step`` returns torch tensors on the device, which rl_games keeps there. Per-step noise comes from
a ``torch.Generator`` on the device (its state is in checkpoints). What stays on the host, per
finished episode only: the draws of the new episode's parameters, start pose and goal (the batch's
numpy generator), and ``mj_setConst`` of its parameters (MuJoCo's C engine).

Per-world parameters: an episode's parameters are applied to the shared host model and refreshed by
``mj_setConst`` exactly as on the CPU backend (``tactile.sim.randomize``), and the resulting rows of
``WORLD_FIELDS`` are copied into batched device fields (``field[world]``), so both backends step
worlds with the same constants.

Differences from the CPU backend, by design of MuJoCo Warp: float32 arithmetic (``put_model`` raises
``opt.tolerance`` to at least 1e-6); on a GPU, steps are not bit-deterministic; ``touch = "object"``
(read from MuJoCo's contact list on the host) is refused, the sensor modes ``skin`` and
``object_native`` work. Overflow of the contact, constraint or sensor-match buffers is checked after
every control step and raises ``PhysicsOverflow`` naming the worlds and the buffer.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from tactile.shared.xp import Draws, put_rows, to_host
from tactile.sim import task as T
from tactile.sim.env import ALL, TactileBatchEnv
from tactile.sim.randomize import WORLD_FIELDS
from tactile.sim.scene import ObjectSpec

NCONMAX = 64
"""Contacts allocated per world (``make_data(nconmax=...)``): a resting ball has 2, a grasp about 10."""
NJMAX = 512
"""Constraint rows allocated per world: a resting ball has 51 (joint limits, tendon limits, contacts)."""

STATE_FIELDS = ("qpos", "qvel", "act", "qacc_warmstart", "ctrl", "qfrc_applied", "xfrc_applied", "eq_active", "mocap_pos", "mocap_quat", "userdata")
"""The ``MjData`` arrays of ``mjSTATE_INTEGRATION`` besides ``time`` (and plugin state, which this
scene has none of): what a checkpoint holds of a world, in MuJoCo's layout on both backends."""


class PhysicsOverflow(RuntimeError):
    """A world ran out of contact, constraint or sensor-match buffer: its physics dropped contacts."""


def _import_warp() -> tuple[Any, Any]:
    try:
        import mujoco_warp as mjw
        import warp as wp
    except ImportError as e:  # pragma: no cover - the pinned environment has both
        raise RuntimeError(f"task.physics = 'warp' needs mujoco-warp and warp-lang ({e}); run `tactile setup`") from e
    # Warp logs its start banner and module loads on stdout, which is the worker's progress protocol
    wp.config.log_level = wp.LOG_WARNING
    return wp, mjw


def warp_device(name: str) -> Any:
    """The Warp device of ``task.device`` (``cpu`` or ``cuda``), with a clear error when there is no GPU."""
    wp, _ = _import_warp()
    wp.init()
    if name == "cuda":
        if not wp.is_cuda_available():
            raise RuntimeError("task.device = 'cuda' but Warp finds no CUDA device (no GPU or no driver); `tactile doctor` shows what is missing, or set task.device = 'cpu'")
        return wp.get_device("cuda:0")
    return wp.get_device("cpu")


def warp_summary() -> dict[str, Any]:
    """Warp's and MuJoCo Warp's versions, the CUDA driver and toolkit Warp sees, and its devices."""
    wp, mjw = _import_warp()
    wp.init()
    driver = wp.get_cuda_driver_version() if wp.is_cuda_available() else None
    toolkit = wp.get_cuda_toolkit_version()
    return {
        "warp": wp.config.version,
        "mujoco_warp": mjw.__version__,
        "cuda_driver": ".".join(map(str, driver)) if driver else None,
        "cuda_toolkit": ".".join(map(str, toolkit)) if toolkit else None,
        "devices": [{"name": str(d), "label": d.name} for d in wp.get_devices()],
    }


def kernel_check() -> dict[str, str]:
    """Compile and run one small Warp kernel on every device: ``{device: "ok (N s)" or the error}``."""
    import time

    wp, _ = _import_warp()

    @wp.kernel
    def _axpy(x: wp.array(dtype=float), y: wp.array(dtype=float)) -> None:  # type: ignore[valid-type]
        i = wp.tid()
        y[i] = 2.0 * x[i] + y[i]

    out: dict[str, str] = {}
    for d in wp.get_devices():
        t0 = time.perf_counter()
        try:
            x = wp.array(np.arange(4, dtype=np.float32), device=d)
            y = wp.zeros(4, dtype=float, device=d)
            wp.launch(_axpy, dim=4, inputs=[x, y], device=d)
            ok = np.allclose(y.numpy(), 2.0 * np.arange(4))
            out[str(d)] = f"ok ({time.perf_counter() - t0:.1f} s)" if ok else "ran, wrong result"
        except Exception as e:
            out[str(d)] = f"error: {e}"
    return out


def step_one_world(model: mujoco.MjModel, data: mujoco.MjData, nstep: int, device: str = "cpu") -> Any:
    """``data``'s state put on ``device`` as one world (``NCONMAX``, ``NJMAX``) and stepped ``nstep``
    times by MuJoCo Warp; its ``mujoco_warp.Data`` (overflow flags unchecked: the caller's)."""
    wp, mjw = _import_warp()
    with wp.ScopedDevice(warp_device(device)):
        wm = mjw.put_model(model)
        wd = mjw.put_data(model, data, nworld=1, nconmax=NCONMAX, njmax=NJMAX)
        for _ in range(nstep):
            mjw.step(wm, wd)
    return wd


def batchable_fields() -> set[str]:
    """The ``mujoco_warp.Model`` fields that take a leading per-world dimension (spec ``("*", ...)``)."""
    from mujoco_warp._src import types

    return {f.name for f in dataclasses.fields(types.Model) if getattr(f.type, "shape", ())[:1] == ("*",)}


def overflow_names(bits: int) -> list[str]:
    """The names of MuJoCo Warp's ``OverflowType`` flags set in ``bits``."""
    from mujoco_warp._src.types import OverflowType

    return [f.name or str(f.value) for f in OverflowType if bits & f.value]


class WarpBatchEnv(TactileBatchEnv):
    """``TactileBatchEnv`` stepped by MuJoCo Warp on ``device`` (see the module doc)."""

    def __init__(
        self,
        object_spec: dict[str, Any] | ObjectSpec,
        regions: list[str],
        tactile_slots: int,
        num_envs: int,
        seed: int,
        task: T.TaskConfig | dict[str, Any] | None = None,
        nconmax: int = NCONMAX,
        njmax: int = NJMAX,
    ) -> None:
        self._nconmax, self._njmax = int(nconmax), int(njmax)
        super().__init__(object_spec, regions, tactile_slots, num_envs, seed, task)

    # --------------------------------------------------------------------------------------------
    # Construction.

    def _make_physics(self, model: mujoco.MjModel) -> None:
        if self.cfg.touch == "object":
            raise ValueError("task.touch = 'object' reads MuJoCo's contact list on the host and does not run with task.physics = 'warp'; use 'skin' or 'object_native'")
        wp, mjw = _import_warp()
        self.wp, self.mjw = wp, mjw
        self.device = warp_device(self.cfg.device)
        n = self.num_envs
        with wp.ScopedDevice(self.device):
            self.wm = mjw.put_model(model)
            self.wd = mjw.make_data(model, nworld=n, nconmax=self._nconmax, njmax=self._njmax)
            self._batched: list[str] = []
            batchable = batchable_fields()
            for f in WORLD_FIELDS:
                if f not in batchable:
                    continue  # not batched by MuJoCo Warp (dof_M0, actuator_length0: absent; dof_length: shared, read only for sleeping, which is off)
                arr = getattr(self.wm, f)
                rows = np.repeat(arr.numpy()[:1], n, axis=0)
                setattr(self.wm, f, wp.array(rows, dtype=arr.dtype))
                self._batched.append(f)
            g = self.wm.opt.gravity
            self.wm.opt.gravity = wp.array(np.repeat(g.numpy()[:1], n, axis=0), dtype=g.dtype)
        self._dirty: set[int] = set(range(n))
        """Worlds whose parameters the device does not hold yet."""
        self._reset_mask = np.zeros(n, dtype=bool)
        self._reset_qpos = np.zeros((n, model.nq))
        self._host = mujoco.MjData(model)
        """A host ``MjData`` for checkpoints and recorder frames (one world at a time)."""
        self._graph: Any = None
        import torch

        self.torch = torch
        self.torch_device = wp.device_to_torch(self.device)
        if self.device.is_cuda:
            # one stream: torch's work (the task, the learner) and Warp's kernels in one order
            torch.cuda.set_stream(wp.stream_to_torch(self.device.stream))

    # --------------------------------------------------------------------------------------------
    # The task's namespace: torch on the Warp device.

    def _zeros(self, shape: tuple[int, ...], dtype: str = "float64") -> Any:
        torch = self.torch
        return torch.zeros(shape, dtype=torch.float32 if dtype == "float64" else getattr(torch, dtype), device=self.torch_device)

    def _to_x(self, a: np.ndarray) -> Any:
        a = np.asarray(a)
        t = self.torch.as_tensor(a, device=self.torch_device)
        return t.to(self.torch.float32) if a.dtype.kind == "f" else t.clone()

    def _make_views(self, model: mujoco.MjModel) -> None:
        """Zero-copy torch views of the device arrays the task reads and writes."""
        wp, d, n = self.wp, self.wd, self.num_envs
        self._qpos = wp.to_torch(d.qpos)
        self._qvel = wp.to_torch(d.qvel)
        self._xpos = wp.to_torch(d.xpos)
        self._sdata = wp.to_torch(d.sensordata)
        self._sxpos = wp.to_torch(d.site_xpos)
        self._sxmat = wp.to_torch(d.site_xmat).reshape(n, model.nsite, 9)
        self._ctrl = wp.to_torch(d.ctrl)
        self._xfrc = wp.to_torch(d.xfrc_applied)
        self._mocap_pos = wp.to_torch(d.mocap_pos)
        self._mocap_quat = wp.to_torch(d.mocap_quat)

    def _make_draws(self, seed: int) -> Draws:
        return Draws(device=self.torch_device, seed=seed)

    def _actions_in(self, actions: Any) -> Any:
        return self.torch.as_tensor(actions, device=self.torch_device).to(self.torch.float32)

    def _rows(self, idx: np.ndarray) -> Any:
        return self.torch.as_tensor(idx, device=self.torch_device)

    # --------------------------------------------------------------------------------------------
    # Device transfers.

    def _sync_params(self) -> None:
        """Copy the parameters of the worlds that changed since the last call (``worlds``, rows
        ``_dirty``) into the batched device fields: one copy per field of just those rows."""
        if not self._dirty:
            return
        rows = np.array(sorted(self._dirty))
        targets = [(getattr(self.wm, f), self.worlds.arrays[f]) for f in self._batched] + [(self.wm.opt.gravity, self.worlds.gravity)]
        for dev, host in targets:
            view = self.wp.to_torch(dev)
            put_rows(view, rows, host[rows].reshape(len(rows), *view.shape[1:]))
        self._dirty.clear()

    def _set_params(self, i: int, p: Any) -> None:
        super()._set_params(i, p)
        self._dirty.add(i)

    def _upload_inputs(self) -> None:
        """Controls, the pushes on the object and the goals (mocap) of every world, on the device."""
        self._ctrl.copy_(self.ctrl_targets)
        self._xfrc[:, self.obj_body, 0:3] = self.push_force
        self._mocap_pos[:, self.target_mocap] = self.goal_pos
        self._mocap_quat[:, self.target_mocap] = self.goal_quat

    def check_overflow(self) -> None:
        """Raise ``PhysicsOverflow`` if any world's buffers overflowed (MuJoCo Warp drops contacts then)."""
        bits = self.wd.overflow.numpy()
        bad = np.flatnonzero(bits)
        if len(bad):
            kinds = sorted({k for b in bits[bad] for k in overflow_names(int(b))})
            raise PhysicsOverflow(
                f"MuJoCo Warp overflow ({', '.join(kinds)}) in {len(bad)} of {self.num_envs} worlds (first: {bad[:5].tolist()}): "
                f"contacts or constraints were dropped; raise nconmax (now {self._nconmax}) or njmax (now {self._njmax}) of WarpBatchEnv, "
                "or the scene's `contact_sensor_maxmatch` numeric for CONTACT_MATCH"
            )

    # --------------------------------------------------------------------------------------------
    # Resets.

    def _write_goals(self, idx: np.ndarray) -> None:
        """Nothing here: the goals reach the mocap bodies with every upload (``_upload_inputs``)."""

    def _reset_world(self, i: int, hand_q: np.ndarray, obj_pos: np.ndarray, obj_quat: np.ndarray, ctrl: np.ndarray) -> None:
        q = self.model.qpos0.copy()
        q[self.hand_qadr] = hand_q
        q[self.obj_qadr : self.obj_qadr + 3] = obj_pos
        q[self.obj_qadr + 3 : self.obj_qadr + 7] = obj_quat
        self._reset_qpos[i] = q
        self._reset_mask[i] = True

    def _finish_resets(self, idx: np.ndarray) -> None:
        wp, mjw, d = self.wp, self.mjw, self.wd
        with wp.ScopedDevice(self.device):
            self._sync_params()
            mjw.reset_data(self.wm, d, reset=wp.array(self._reset_mask, dtype=bool))
            put_rows(self._qpos, idx, self._reset_qpos[idx])
            self._upload_inputs()
            mjw.forward(self.wm, d)
        self._reset_mask[idx] = False

    # --------------------------------------------------------------------------------------------
    # Stepping.

    def _step_all(self) -> None:
        """``substeps`` physics steps of every world (one CUDA graph on a GPU)."""
        wp, mjw = self.wp, self.mjw
        if not self.device.is_cuda:
            for _ in range(self.substeps):
                mjw.step(self.wm, self.wd)
            return
        if self._graph is None:
            with wp.ScopedCapture() as capture:
                for _ in range(self.substeps):
                    mjw.step(self.wm, self.wd)
            self._graph = capture.graph
        wp.capture_launch(self._graph)

    def _simulate(self) -> None:
        wp, mjw = self.wp, self.mjw
        with wp.ScopedDevice(self.device):
            self._sync_params()
            self._upload_inputs()
            if self.cfg.tactile_average:
                total = self.torch.zeros_like(self.wrench)
                for _ in range(self.substeps):
                    mjw.step(self.wm, self.wd)
                    total += self._read_wrench(ALL)
                self.wrench = total / self.substeps
            else:
                self._step_all()
                self.wrench = self._read_wrench(ALL)
        self.check_overflow()

    # --------------------------------------------------------------------------------------------
    # State and frames (through one host MjData, in MuJoCo's state layout).

    def _physics_state(self) -> np.ndarray:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        arrays = {f: getattr(self.wd, f).numpy() for f in STATE_FIELDS}
        times = self.wd.time.numpy()
        h = self._host
        phys = np.zeros((self.num_envs, mujoco.mj_stateSize(self.model, spec)))
        for i in range(self.num_envs):
            for f, a in arrays.items():
                getattr(h, f)[...] = a[i].reshape(getattr(h, f).shape)
            h.time = float(times[i])
            mujoco.mj_getState(self.model, h, phys[i], spec)
        return phys

    def _set_physics_state(self, phys: np.ndarray) -> None:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        h, n = self._host, self.num_envs
        arrays = {f: np.zeros((n, *np.shape(getattr(h, f)))) for f in STATE_FIELDS}
        times = np.zeros(n)
        for i in range(n):
            mujoco.mj_resetData(self.model, h)
            mujoco.mj_setState(self.model, h, phys[i], spec)
            for f in STATE_FIELDS:
                arrays[f][i] = getattr(h, f)
            times[i] = h.time
        wp, mjw, d = self.wp, self.mjw, self.wd
        with wp.ScopedDevice(self.device):
            self._sync_params()
            mjw.reset_data(self.wm, d)
            for f in STATE_FIELDS:
                dev = getattr(d, f)
                dev.assign(arrays[f].reshape(dev.numpy().shape).astype(dev.numpy().dtype))
            d.time.assign(times)
            mjw.forward(self.wm, d)

    def _frame_data(self, index: int) -> mujoco.MjData:
        m, h = self.worlds.load(index), self._host
        h.qpos[:] = to_host(self._qpos[index])
        h.qvel[:] = to_host(self._qvel[index])
        h.ctrl[:] = to_host(self.ctrl_targets[index])
        h.mocap_pos[:] = to_host(self._mocap_pos[index])
        h.mocap_quat[:] = to_host(self._mocap_quat[index])
        h.time = float(self.wd.time.numpy()[index])
        mujoco.mj_kinematics(m, h)
        return h

    def world(self, i: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The shared host model with world ``i``'s parameters and a host copy of its kinematics."""
        return self.worlds.load(i), self._frame_data(i)


def describe(env: WarpBatchEnv) -> dict[str, Any]:
    """The env's device model: device, versions, buffer sizes, the per-world fields, the solver tolerance."""
    wp = env.wp
    return {
        "device": str(env.device),
        "device_name": env.device.name,
        "warp": wp.config.version,
        "mujoco_warp": env.mjw.__version__,
        "nworld": env.num_envs,
        "nconmax": env._nconmax,
        "njmax": env._njmax,
        "batched_fields": list(env._batched) + ["opt.gravity"],
        "tolerance": float(env.wm.opt.tolerance.numpy()[0]),
    }


__all__ = ["NCONMAX", "NJMAX", "PhysicsOverflow", "WarpBatchEnv", "describe", "overflow_names", "warp_device"]
