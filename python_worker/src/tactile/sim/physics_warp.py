"""The worlds on MuJoCo Warp (``task.physics = "warp"``): ``WarpPhysics``, and the Warp helpers that
``tactile doctor``, ``env-check`` and the parity checks use.

The same compiled scene (same XML, same hash) is put on the device once with
``mujoco_warp.put_model``, all worlds live in one ``mujoco_warp.Data`` of ``nworld = num_envs``, and
one control step is ``substeps`` calls of ``mujoco_warp.step`` for every world at once (captured as
one CUDA graph on a GPU).

The task runs on the device too, with the environment's one code path: the task arrays (targets,
goals, counters, offsets, wrenches) are torch tensors on the Warp device, the physics arrays the task
reads (``qpos``, ``qvel``, ``xpos``, ``sensordata``, ``site_xpos``, ``site_xmat``) are zero-copy torch
views of the ``mujoco_warp.Data`` (``wp.to_torch``), and the per-step logic (actions, noise,
observations, rewards, terminations) is the same functions over the ``tactile.shared.xp`` namespace,
in float32. ``step`` returns torch tensors on the device, which rl_games keeps there. Per-step noise
comes from a ``torch.Generator`` on the device (its state is in checkpoints). What stays on the host,
per finished episode only: the draws of the new episode's parameters, start pose and goal (the
batch's numpy generator), and ``mj_setConst`` of its parameters (MuJoCo's C engine).

Per-world parameters: an episode's parameters are applied to the shared host model and refreshed by
``mj_setConst`` exactly as on the C engine (``tactile.sim.randomize``), and the resulting rows of
``WORLD_FIELDS`` are copied into batched device fields (``field[world]``), so both backends step
worlds with the same constants.

Differences from the C engine, by design of MuJoCo Warp: float32 arithmetic (``put_model`` raises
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

from tactile.shared import core
from tactile.shared.xp import Array, Draws, put_rows, to_host
from tactile.sim.physics import ALL, PhysicsSetup, StepInputs
from tactile.sim.randomize import WORLD_FIELDS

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


def warp_report() -> dict[str, Any]:
    """What ``tactile doctor`` shows of Warp (``gpu-info``): ``warp_summary`` and ``kernel_check``."""
    return {**warp_summary(), "kernels": kernel_check()}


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


class WarpPhysics:
    """``tactile.sim.physics.Physics`` on MuJoCo Warp on ``setup.device_name`` (see the module doc);
    ``nconmax`` and ``njmax`` are the contacts and constraint rows allocated per world."""

    def __init__(self, setup: PhysicsSetup, nconmax: int = NCONMAX, njmax: int = NJMAX) -> None:
        if setup.reader.from_contacts:
            raise ValueError("task.touch = 'object' reads MuJoCo's contact list on the host and does not run with task.physics = 'warp'; use 'skin' or 'object_native'")
        self.setup = setup
        self.model, self.worlds, self.num_envs = setup.model, setup.worlds, setup.num_envs
        self.nconmax, self.njmax = int(nconmax), int(njmax)
        wp, mjw = _import_warp()
        self.wp, self.mjw = wp, mjw
        self.device = warp_device(setup.device_name)
        model, n = setup.model, setup.num_envs
        with wp.ScopedDevice(self.device):
            self.wm = mjw.put_model(model)
            self.wd = mjw.make_data(model, nworld=n, nconmax=self.nconmax, njmax=self.njmax)
            self.batched: list[str] = []
            """The ``WORLD_FIELDS`` the device holds per world."""
            batchable = batchable_fields()
            for f in WORLD_FIELDS:
                if f not in batchable:
                    continue  # not batched by MuJoCo Warp (dof_M0, actuator_length0: absent; dof_length: shared, read only for sleeping, which is off)
                arr = getattr(self.wm, f)
                rows = np.repeat(arr.numpy()[:1], n, axis=0)
                setattr(self.wm, f, wp.array(rows, dtype=arr.dtype))
                self.batched.append(f)
            g = self.wm.opt.gravity
            self.wm.opt.gravity = wp.array(np.repeat(g.numpy()[:1], n, axis=0), dtype=g.dtype)
        self.dirty: set[int] = set(range(n))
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
        # zero-copy torch views of the device arrays the task reads and writes
        d = self.wd
        self.qpos = wp.to_torch(d.qpos)
        self.qvel = wp.to_torch(d.qvel)
        self.xpos = wp.to_torch(d.xpos)
        self.sensordata = wp.to_torch(d.sensordata)
        self.site_xpos = wp.to_torch(d.site_xpos)
        self.site_xmat = wp.to_torch(d.site_xmat).reshape(n, model.nsite, 9)
        self._ctrl = wp.to_torch(d.ctrl)
        self._xfrc = wp.to_torch(d.xfrc_applied)
        self._mocap_pos = wp.to_torch(d.mocap_pos)
        self._mocap_quat = wp.to_torch(d.mocap_quat)

    # -- the task's namespace: float32 torch on the Warp device

    def zeros(self, shape: tuple[int, ...], dtype: str = "float64") -> Array:
        torch = self.torch
        return torch.zeros(shape, dtype=torch.float32 if dtype == "float64" else getattr(torch, dtype), device=self.torch_device)

    def asarray(self, a: np.ndarray) -> Array:
        a = np.asarray(a)
        t = self.torch.as_tensor(a, device=self.torch_device)
        return t.to(self.torch.float32) if a.dtype.kind == "f" else t.clone()

    def actions(self, actions: Any) -> Array:
        return self.torch.as_tensor(actions, device=self.torch_device).to(self.torch.float32)

    def index(self, idx: np.ndarray) -> Any:
        return self.torch.as_tensor(idx, device=self.torch_device)

    def draws(self, rng: np.random.Generator, seed: int) -> Draws:
        """A torch generator on the device, seeded with the batch."""
        return Draws(device=self.torch_device, seed=seed)

    # -- device transfers

    def sync_params(self) -> None:
        """Copy the parameters of the worlds that changed since the last call (``worlds``, rows
        ``dirty``) into the batched device fields: one copy per field of just those rows."""
        if not self.dirty:
            return
        rows = np.array(sorted(self.dirty))
        targets = [(getattr(self.wm, f), self.worlds.arrays[f]) for f in self.batched] + [(self.wm.opt.gravity, self.worlds.gravity)]
        for dev, host in targets:
            view = self.wp.to_torch(dev)
            put_rows(view, rows, host[rows].reshape(len(rows), *view.shape[1:]))
        self.dirty.clear()

    def params_changed(self, i: int) -> None:
        self.dirty.add(i)

    def _upload(self, inputs: StepInputs) -> None:
        """Controls, the pushes on the object and the goals (mocap) of every world, on the device."""
        s = self.setup
        self._ctrl.copy_(inputs.ctrl)
        self._xfrc[:, s.object_body, 0:3] = inputs.push
        self._mocap_pos[:, s.target_mocap] = inputs.goal_pos
        self._mocap_quat[:, s.target_mocap] = inputs.goal_quat

    def check_overflow(self) -> None:
        """Raise ``PhysicsOverflow`` if any world's buffers overflowed (MuJoCo Warp drops contacts then)."""
        bits = self.wd.overflow.numpy()
        bad = np.flatnonzero(bits)
        if len(bad):
            kinds = sorted({k for b in bits[bad] for k in overflow_names(int(b))})
            raise PhysicsOverflow(
                f"MuJoCo Warp overflow ({', '.join(kinds)}) in {len(bad)} of {self.num_envs} worlds (first: {bad[:5].tolist()}): "
                f"contacts or constraints were dropped; raise nconmax (now {self.nconmax}) or njmax (now {self.njmax}) of WarpPhysics, "
                "or the scene's `contact_sensor_maxmatch` numeric for CONTACT_MATCH"
            )

    # -- resets

    def write_goals(self, idx: np.ndarray, goal_pos: Array, goal_quat: Array) -> None:
        """Nothing here: the goals reach the mocap bodies with every upload."""

    def reset_world(self, i: int, qpos: np.ndarray, ctrl: np.ndarray) -> None:
        self._reset_qpos[i] = qpos
        self._reset_mask[i] = True

    def finish_resets(self, idx: np.ndarray, inputs: StepInputs) -> None:
        wp, mjw, d = self.wp, self.mjw, self.wd
        with wp.ScopedDevice(self.device):
            self.sync_params()
            mjw.reset_data(self.wm, d, reset=wp.array(self._reset_mask, dtype=bool))
            put_rows(self.qpos, idx, self._reset_qpos[idx])
            self._upload(inputs)
            mjw.forward(self.wm, d)
        self._reset_mask[idx] = False

    # -- stepping and sensing

    def step_all(self) -> None:
        """``substeps`` physics steps of every world (one CUDA graph on a GPU)."""
        wp, mjw = self.wp, self.mjw
        if not self.device.is_cuda:
            for _ in range(self.setup.substeps):
                mjw.step(self.wm, self.wd)
            return
        if self._graph is None:
            with wp.ScopedCapture() as capture:
                for _ in range(self.setup.substeps):
                    mjw.step(self.wm, self.wd)
            self._graph = capture.graph
        wp.capture_launch(self._graph)

    def step(self, inputs: StepInputs) -> Array:
        wp, mjw, k = self.wp, self.mjw, self.setup.substeps
        with wp.ScopedDevice(self.device):
            self.sync_params()
            self._upload(inputs)
            if self.setup.average_touch:
                wrench = self.zeros((self.num_envs, core.NUM_REGIONS, 6))
                for _ in range(k):
                    mjw.step(self.wm, self.wd)
                    wrench += self.region_wrench(ALL)
                wrench = wrench / k
            else:
                self.step_all()
                wrench = self.region_wrench(ALL)
        self.check_overflow()
        return wrench

    def region_wrench(self, idx: Any) -> Array:
        return self.setup.reader.from_sensors(self.sensordata[idx], self.site_xpos[idx], self.site_xmat[idx])

    # -- checkpoints and frames (through one host MjData, in MuJoCo's state layout)

    def get_state(self) -> np.ndarray:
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

    def set_state(self, phys: np.ndarray) -> None:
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
            self.sync_params()
            mjw.reset_data(self.wm, d)
            for f in STATE_FIELDS:
                dev = getattr(d, f)
                dev.assign(arrays[f].reshape(dev.numpy().shape).astype(dev.numpy().dtype))
            d.time.assign(times)
            mjw.forward(self.wm, d)

    def frame_data(self, i: int) -> mujoco.MjData:
        m, h = self.worlds.load(i), self._host
        h.qpos[:] = to_host(self.qpos[i])
        h.qvel[:] = to_host(self.qvel[i])
        h.ctrl[:] = to_host(self._ctrl[i])
        h.mocap_pos[:] = to_host(self._mocap_pos[i])
        h.mocap_quat[:] = to_host(self._mocap_quat[i])
        h.time = float(self.wd.time.numpy()[i])
        mujoco.mj_kinematics(m, h)
        return h

    def world(self, i: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The shared host model with world ``i``'s parameters and a host copy of its kinematics."""
        return self.worlds.load(i), self.frame_data(i)

    def describe(self) -> dict[str, Any]:
        """The device model: device, versions, buffer sizes, the per-world fields, the solver tolerance."""
        return {
            "device": str(self.device),
            "device_name": self.device.name,
            "warp": self.wp.config.version,
            "mujoco_warp": self.mjw.__version__,
            "nworld": self.num_envs,
            "nconmax": self.nconmax,
            "njmax": self.njmax,
            "batched_fields": list(self.batched) + ["opt.gravity"],
            "tolerance": float(self.wm.opt.tolerance.numpy()[0]),
        }
