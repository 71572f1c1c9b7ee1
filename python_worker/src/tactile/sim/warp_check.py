"""One physics step on MuJoCo Warp against MuJoCo's C engine, from recorded states.

``recorded_states()`` steps three states with the C engine: the tennis ball at rest on the open
hand, the ball grasped by the closing fingers, and the fingers curled onto each other with the
ball away. ``one_step(model, data)`` steps a copy of a state once on each engine and returns how
far apart they end: the tests (``tests/test_warp.py``) assert on it and ``benchmarks/bench_warp.py``
prints it, so the figures in docs/gpu.md are the ones anyone can rerun.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from tactile.shared import core
from tactile.sim import constants as C
from tactile.sim.envcheck import drop_and_settle
from tactile.sim.physics_warp import overflow_names, step_one_world
from tactile.sim.sensors import RegionLayout

STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def state_of(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    s = np.zeros(mujoco.mj_stateSize(m, STATE))
    mujoco.mj_getState(m, d, s, STATE)
    return s


def hand_hand_contacts(m: mujoco.MjModel, d: mujoco.MjData) -> int:
    """Contacts of ``d`` between two hand geoms (neither on the object)."""
    obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, C.OBJECT_BODY)
    return sum(1 for c in d.contact[: d.ncon] if obj not in (m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]))


def recorded_states() -> dict[str, tuple[mujoco.MjModel, mujoco.MjData]]:
    """``{"rest", "grasp", "finger_on_finger"}``: one model, three states stepped by the C engine."""
    rest = drop_and_settle({"name": core.DEFAULT_OBJECT}, settle_s=1.0)
    m = rest.model
    grasp = mujoco.MjData(m)
    mujoco.mj_setState(m, grasp, state_of(m, rest.data), STATE)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    grasp.ctrl[:] = np.clip(0.6 * hi, lo, hi)
    mujoco.mj_step(m, grasp, nstep=150)
    curl = mujoco.MjData(m)
    mujoco.mj_resetData(m, curl)
    q = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, C.OBJECT_JOINT)]
    curl.qpos[q : q + 3] = [1.0, 1.2, 0.6]  # 30 cm beside the hand, in the air
    curl.ctrl[:] = hi
    mujoco.mj_step(m, curl, nstep=400)
    return {"rest": (m, rest.data), "grasp": (m, grasp), "finger_on_finger": (m, curl)}


def one_step(m: mujoco.MjModel, d0: mujoco.MjData, device: str = "cpu") -> dict[str, Any]:
    """Step ``d0``'s state once on both engines; the differences after the step.

    ``sensordata_abs``: largest absolute difference of any sensor value; ``force_scale``: the
    state's largest region force (N), so ``sensordata_abs / max(1, force_scale)`` is relative;
    ``qacc_abs``: largest difference of ``qacc``; ``qfrc_abs``: the same in the inertia metric,
    ``max |M (qacc_warp - qacc_c)|`` (N, N·m), with ``qfrc_scale = max(1, max |M qacc_c|)``;
    ``qpos_abs``; contacts of each engine; MuJoCo Warp's overflow flags.
    """
    wd = step_one_world(m, d0, 1, device)
    w = {f: getattr(wd, f).numpy()[0] for f in ("sensordata", "qacc", "qpos")}
    contacts_warp, overflow = int(wd.nacon.numpy()[0]), int(wd.overflow.numpy()[0])
    c = mujoco.MjData(m)
    mujoco.mj_setState(m, c, state_of(m, d0), STATE)
    mujoco.mj_step(m, c)

    def mul_m(v: np.ndarray) -> np.ndarray:
        out = np.zeros(m.nv)
        mujoco.mj_mulM(m, c, out, np.asarray(v, dtype=np.float64))
        return out

    L = RegionLayout.from_model(m)
    return {
        "contacts_c": int(c.ncon),
        "contacts_warp": contacts_warp,
        "overflow": overflow_names(overflow),
        "force_scale": float(np.linalg.norm(c.sensordata[L.sensor_rows][:, 1:4], axis=1).max()),
        "sensordata_abs": float(np.abs(w["sensordata"] - c.sensordata).max()),
        "qacc_abs": float(np.abs(w["qacc"] - c.qacc).max()),
        "qfrc_abs": float(np.abs(mul_m(w["qacc"] - c.qacc)).max()),
        "qfrc_scale": float(max(1.0, np.abs(mul_m(c.qacc)).max())),
        "qpos_abs": float(np.abs(w["qpos"] - c.qpos).max()),
        "hand_hand_contacts": hand_hand_contacts(m, d0),
    }
