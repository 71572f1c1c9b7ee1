"""Read the 19 region wrenches: ``[19, 6]`` per environment, force in the region's site frame and
torque about the region's centre, both acting ON the hand.

The native contact sensors (see ``tactile.sim.scene``) report, per region, the net force and torque of
the matched contacts in the world frame, with the torque about the force-weighted contact centroid.
``to_site_frame`` rotates them into the site frame and moves the torque to the site centre, in one
vectorised step for any leading batch shape (envs, substeps). ``python_region_wrench`` is the
reference implementation from ``data.contact`` (``mj_contactForce``) and the way to get object-only
readings with geom exclusivity. Noise is added in Python (MuJoCo's sensor ``noise`` attribute does
not change the simulated values). ``sense`` turns noisy wrenches into what the task's sensing model
reports (``task.tactile_encoding`` and its range and resolution; docs/environment.md, "Sensing
models"); ``env`` applies them in the order noise, encoding, saturation, quantisation.

What a region feels is ``task.touch`` (declared in the Rust core):

- ``skin`` (default): native sensors, contacts of the region's collision geom inside its box, any
  partner (object, floor, finger-finger pairs), as a real skin.
- ``object``: hand-object contacts of the region's own geom inside its box (exclusive, like
  ``skin``), computed from ``data.contact`` with ``mj_contactForce`` (about 15 % slower per env
  step than ``skin``).
- ``object_native``: native sensors with ``body2=object``: hand-object contacts inside the box, any
  hand geom. Fast, but where boxes of neighbouring links overlap (the proximal phalanx and the palm
  patch at a flexed knuckle) a contact counts twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tactile.shared import core
from tactile.shared.settings import choices, not_a_choice
from tactile.shared.xp import Array, Draws, ns
from tactile.sim import constants as C


@dataclass(frozen=True)
class RegionLayout:
    """Indices into ``MjModel``/``MjData`` arrays for the 19 regions, resolved once by name."""

    site_ids: np.ndarray
    """``int[19]`` region site ids, catalog order."""
    geom_ids: np.ndarray
    """``int[19]`` region collision geom ids."""
    sensor_rows: np.ndarray
    """``int[19, 10]`` gather index into ``sensordata`` of the geom-mode sensors."""
    object_sensor_rows: np.ndarray | None
    """Same for the object-mode sensors, when the scene has them."""
    sensor_span: tuple[int, int]
    """``[start, stop)`` of the geom-mode block in ``sensordata`` (contiguous, catalog order)."""
    object_body: int

    @staticmethod
    def from_model(model: mujoco.MjModel) -> RegionLayout:
        regs = core.regions()
        site_ids, geom_ids, rows, orows = [], [], [], []
        have_obj = True
        for r in regs:
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, r.site_name)
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, r.geom)
            sen = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, r.site_name)
            if min(sid, gid, sen) < 0:
                raise ValueError(f"region {r.name}: site, geom or sensor missing from the model")
            if model.sensor_dim[sen] != C.CONTACT_SENSOR_WIDTH:
                raise ValueError(f"sensor {r.site_name} has dim {model.sensor_dim[sen]}, expected 10")
            site_ids.append(sid)
            geom_ids.append(gid)
            adr = model.sensor_adr[sen]
            rows.append(np.arange(adr, adr + C.CONTACT_SENSOR_WIDTH))
            osen = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, core.REGION_OBJECT_SENSOR_PREFIX + r.name)
            if osen < 0:
                have_obj = False
            else:
                oadr = model.sensor_adr[osen]
                orows.append(np.arange(oadr, oadr + C.CONTACT_SENSOR_WIDTH))
        rows_a = np.array(rows)
        start = int(rows_a[0, 0])
        if not np.array_equal(rows_a.reshape(-1), np.arange(start, start + rows_a.size)):
            raise ValueError("region sensors are not contiguous in sensordata")
        return RegionLayout(
            site_ids=np.array(site_ids),
            geom_ids=np.array(geom_ids),
            sensor_rows=rows_a,
            object_sensor_rows=np.array(orows) if have_obj else None,
            sensor_span=(start, start + rows_a.size),
            object_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.OBJECT_BODY),
        )


def to_site_frame(raw: Array, site_xpos: Array, site_xmat: Array, sign: float = 1.0) -> Array:
    """Contact-sensor rows to region wrenches.

    ``raw``: ``[..., 19, 10]`` (found, force, torque about the centroid, centroid), world frame.
    ``site_xpos``: ``[..., 19, 3]``; ``site_xmat``: ``[..., 19, 9]`` or ``[..., 19, 3, 3]``.
    Returns ``[..., 19, 6]``: ``[R^T f, R^T (t + (p - c) x f)]`` times ``sign`` (+1 for geom-mode
    sensors, which report the force on the hand; -1 for object-mode ones). numpy arrays or torch tensors.
    """
    xp = ns(raw)
    f = raw[..., 1:4]
    t = raw[..., 4:7]
    r = raw[..., 7:10] - site_xpos
    # Zero-contact rows have f = 0 and pos = 0: r is then -c but r x 0 = 0, so no masking needed.
    # r x f written out (np.cross is slow on small arrays)
    tc = xp.empty_like(t)
    tc[..., 0] = t[..., 0] + r[..., 1] * f[..., 2] - r[..., 2] * f[..., 1]
    tc[..., 1] = t[..., 1] + r[..., 2] * f[..., 0] - r[..., 0] * f[..., 2]
    tc[..., 2] = t[..., 2] + r[..., 0] * f[..., 1] - r[..., 1] * f[..., 0]
    R = site_xmat.reshape(*site_xmat.shape[:-1], 3, 3) if site_xmat.shape[-1] == 9 else site_xmat
    # R^T v for row-major R: v @ R
    out = xp.concatenate([xp.einsum("...i,...ij->...j", f, R), xp.einsum("...i,...ij->...j", tc, R)], axis=-1)
    if sign != 1.0:
        out *= sign
    return out


@dataclass(frozen=True)
class TouchReader:
    """What the regions feel (``task.touch``, see the module doc) and where it is read: from the
    native sensors, batched over worlds (``skin``, ``object_native``), or from one world's contact
    list on the host (``object``)."""

    layout: RegionLayout
    mode: str

    def __post_init__(self) -> None:
        if self.mode not in choices("task", "touch"):
            raise not_a_choice("task", "touch", self.mode)
        if self.mode == "object_native" and self.layout.object_sensor_rows is None:
            raise ValueError("the scene was built without object sensors (build_scene(object_sensors=True))")

    @property
    def from_contacts(self) -> bool:
        """Read from the contact list, one host ``MjData`` at a time (``contact_wrench``)."""
        return self.mode == "object"

    @property
    def rows(self) -> np.ndarray:
        """``int[19, 10]`` the sensor rows of the mode (``from_contacts`` has none)."""
        rows = self.layout.sensor_rows if self.mode == "skin" else self.layout.object_sensor_rows
        if rows is None or self.from_contacts:
            raise ValueError(f"task.touch = {self.mode!r} reads no sensors")
        return rows

    @property
    def sign(self) -> float:
        """+1 for the geom-mode sensors (the force on the hand), -1 for the object-mode ones."""
        return 1.0 if self.mode == "skin" else -1.0

    def from_sensors(self, sensordata: Array, site_xpos: Array, site_xmat: Array) -> Array:
        """``[N, 19, 6]`` from ``[N, ...]`` rows of ``sensordata``, ``site_xpos`` and ``site_xmat``."""
        ids = self.layout.site_ids
        return to_site_frame(sensordata[:, self.rows], site_xpos[:, ids], site_xmat[:, ids], self.sign)

    def contact_wrench(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """``[19, 6]`` of one world from its contact list (``object``)."""
        return python_region_wrench(model, data, self.layout, self.layout.object_body)


def read_regions(model: mujoco.MjModel, data: mujoco.MjData, layout: RegionLayout, mode: str = "skin") -> np.ndarray:
    """``[19, 6]`` region wrenches of one environment from its current ``MjData``."""
    if mode == "skin":
        raw = data.sensordata[layout.sensor_rows]
        return to_site_frame(raw, data.site_xpos[layout.site_ids], data.site_xmat[layout.site_ids], 1.0)
    if mode == "object_native":
        if layout.object_sensor_rows is None:
            raise ValueError("the scene was built without object sensors (build_scene(object_sensors=True))")
        raw = data.sensordata[layout.object_sensor_rows]
        return to_site_frame(raw, data.site_xpos[layout.site_ids], data.site_xmat[layout.site_ids], -1.0)
    if mode == "object":
        return python_region_wrench(model, data, layout, only_body=layout.object_body)
    raise ValueError(f"unknown touch mode `{mode}`; expected skin, object or object_native (task.touch)")


def python_region_wrench(
    model: mujoco.MjModel, data: mujoco.MjData, layout: RegionLayout, only_body: int | None = None
) -> np.ndarray:
    """Reference path: ``[19, 6]`` from ``data.contact`` and ``mj_contactForce``.

    A contact counts for a region when one of its geoms is the region's geom and its point lies
    strictly inside the region's box; with ``only_body`` the other geom must belong to that body.
    Matches the native geom-mode sensors (``only_body=None``) to round-off.
    """
    out = np.zeros((core.NUM_REGIONS, 6))
    ncon = data.ncon
    if ncon == 0:
        return out
    f6 = np.zeros(6)
    geom_to_regions: dict[int, list[int]] = {}
    for k, g in enumerate(layout.geom_ids):
        geom_to_regions.setdefault(int(g), []).append(k)
    for i in range(ncon):
        con = data.contact[i]
        if con.efc_address < 0:
            continue
        g0, g1 = int(con.geom[0]), int(con.geom[1])
        for side, (hg, other) in enumerate(((g0, g1), (g1, g0))):
            regs = geom_to_regions.get(hg)
            if regs is None:
                continue
            if only_body is not None and model.geom_bodyid[other] != only_body:
                continue
            mujoco.mj_contactForce(model, data, i, f6)
            frame = con.frame.reshape(3, 3)
            fw = frame.T @ f6[:3]  # force on geom[1], world frame
            tw = frame.T @ f6[3:]
            if side == 0:  # the hand geom is geom[0]: it receives the opposite force
                fw, tw = -fw, -tw
            for k in regs:
                sid = layout.site_ids[k]
                R = data.site_xmat[sid].reshape(3, 3)
                local = R.T @ (con.pos - data.site_xpos[sid])
                if np.all(np.abs(local) < model.site_size[sid]):
                    out[k, :3] += R.T @ fw
                    out[k, 3:] += R.T @ (tw + np.cross(con.pos - data.site_xpos[sid], fw))
    return out


def add_noise(wrench: Array, draws: Draws, force_std: float, torque_std: float) -> Array:
    """Zero-mean Gaussian noise on ``[..., 19, 6]`` wrenches (forces in N, torques in N m), in place."""
    if force_std > 0:
        wrench[..., 0:3] += draws.normal(force_std, tuple(wrench[..., 0:3].shape))
    if torque_std > 0:
        wrench[..., 3:6] += draws.normal(torque_std, tuple(wrench[..., 3:6].shape))
    return wrench


NORMAL_AXIS: dict[str, int] = {"THdis": 0, "THprox": 0}
"""Site axis of a region's inward surface normal where it is not ``y`` (1). Every box covers the
palmar half of its link (``mjcf/regions.toml``): the palmar face is on the -y side of the site frame
(the palm patches, the finger links, the thumb metacarpal) or on the -x side (the thumb's two
phalanges), so an object pressing on it pushes the hand along +y (+x): the ``normal`` reading."""


def normal_axes(names: list[str]) -> np.ndarray:
    """``int[len(names)]`` the site axis of each region's inward normal (``NORMAL_AXIS``)."""
    return np.array([NORMAL_AXIS.get(n, 1) for n in names], dtype=np.int64)


def sense(wrench: Array, encoding: str, axes: np.ndarray, threshold: float = 0.1, range_: float = 0.0, resolution: float = 0.0) -> Array:
    """What the regions' sensors report, ``[..., R, 6]`` from (noisy) wrenches ``[..., R, 6]`` (N, N m)
    of the regions whose normal axes are ``axes`` (``int[R]``, ``normal_axes``); numpy or torch.

    ``encoding`` (``task.tactile_encoding``): ``wrench6`` keeps the wrench, ``force3`` the force
    (torques 0), ``normal`` puts ``max(0, F[axis])`` in slot 0, ``magnitude`` ``|F|``, ``binary``
    ``1.0`` where ``|F| > threshold`` (else 0); every other slot is 0. Then the force readings are
    saturated at ``range_`` (``±range_``; ``[0, range_]`` for ``normal`` and ``magnitude``; 0 = none) and
    quantised to multiples of ``resolution`` (round half to even; 0 = none). Torques and ``binary``
    are neither. The default (``wrench6``, no range, no resolution) returns ``wrench`` itself."""
    if encoding == "wrench6" and range_ == 0 and resolution == 0:
        return wrench
    xp = ns(wrench)
    f = wrench[..., 0:3]
    out = xp.zeros_like(wrench)
    if encoding == "wrench6":
        out[...] = wrench
    elif encoding == "force3":
        out[..., 0:3] = f
    elif encoding == "normal":
        out[..., 0] = f[..., np.arange(len(axes)), axes].clip(0.0, None)
    elif encoding in ("magnitude", "binary"):
        mag = xp.linalg.norm(f, axis=-1)
        if encoding == "binary":
            out[..., 0] = mag > threshold
            return out
        out[..., 0] = mag
    else:
        raise not_a_choice("task", "tactile_encoding", encoding)
    read = out[..., 0:3] if encoding in ("wrench6", "force3") else out[..., 0:1]
    if range_ > 0:
        read[...] = read.clip(-range_ if encoding in ("wrench6", "force3") else 0.0, range_)
    if resolution > 0:
        read[...] = xp.round(read / resolution) * resolution
    return out


def world_force(wrench: np.ndarray, site_xmat: np.ndarray) -> np.ndarray:
    """Site-frame forces ``[..., 19, 6]`` back to world-frame forces ``[..., 19, 3]``."""
    R = site_xmat.reshape(*site_xmat.shape[:-1], 3, 3) if site_xmat.shape[-1] == 9 else site_xmat
    return np.einsum("...ij,...j->...i", R, wrench[..., 0:3])
