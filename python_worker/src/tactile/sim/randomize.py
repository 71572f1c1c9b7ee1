"""Per-episode domain randomisation of one environment's compiled model, without recompiling.

``sample_params`` draws the physical parameters of an episode (object mass and centre of mass,
friction, hand joint damping, gravity, push probability) from the batch's generator;
``ModelRandomizer.apply`` writes them into that environment's own ``MjModel`` and refreshes the
derived constants with ``mj_setConst``. Three pitfalls of editing a compiled model are handled here:
``body_sameframe`` is cleared for the object once (otherwise a CoM offset is ignored), the object
geom keeps priority 1 (so its friction is used), and ``mj_setConst`` runs before the episode's
initial state is written (it overwrites ``MjData``). The parameters are plain arrays so that
``get_state``/``set_state`` can store and re-apply them exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tactile.sim import constants as C
from tactile.sim.scene import com_inertia
from tactile.sim.task import TaskConfig


@dataclass
class EpisodeParams:
    """The randomised physics of one episode of one environment."""

    mass: float
    com: np.ndarray
    friction: float
    damping: np.ndarray
    gravity: np.ndarray
    push_prob: float

    def as_dict(self) -> dict[str, object]:
        return {
            "mass": float(self.mass),
            "com": self.com.copy(),
            "friction": float(self.friction),
            "damping": self.damping.copy(),
            "gravity": self.gravity.copy(),
            "push_prob": float(self.push_prob),
        }

    @staticmethod
    def from_dict(d: dict[str, object]) -> EpisodeParams:
        return EpisodeParams(
            mass=float(d["mass"]),  # type: ignore[arg-type]
            com=np.array(d["com"], dtype=float),
            friction=float(d["friction"]),  # type: ignore[arg-type]
            damping=np.array(d["damping"], dtype=float),
            gravity=np.array(d["gravity"], dtype=float),
            push_prob=float(d["push_prob"]),  # type: ignore[arg-type]
        )


WORLD_FIELDS = (
    "body_mass",
    "body_ipos",
    "body_iquat",
    "body_inertia",
    "body_subtreemass",
    "body_invweight0",
    "dof_damping",
    "dof_invweight0",
    "dof_M0",
    "dof_length",
    "light_poscom0",
    "geom_friction",
    "tendon_length0",
    "tendon_invweight0",
    "actuator_length0",
    "actuator_acc0",
)
"""The ``MjModel`` arrays an episode's parameters change, directly or through ``mj_setConst``: the
per-world state of a batch that shares one model (``WorldParams``). A test compares, field by field,
a shared model with a world's arrays written in against a model of its own with the same episode
applied."""


class WorldParams:
    """Per-world copies of ``WORLD_FIELDS`` (and gravity) for ``n`` worlds sharing one ``MjModel``:
    an episode's parameters are applied to the shared model once (``store``), and its arrays are
    written back before the world is stepped (``load``). A few kilobytes per world instead of a
    model copy (about 8.5 MB with the hand's meshes)."""

    def __init__(self, model: mujoco.MjModel, n: int) -> None:
        self.model = model
        self.arrays = {f: np.repeat(getattr(model, f)[None].copy(), n, axis=0) for f in WORLD_FIELDS}
        self.gravity = np.repeat(model.opt.gravity[None].copy(), n, axis=0)
        self.loaded = -1
        """The world whose arrays the shared model holds now (-1: none known)."""

    def store(self, i: int) -> None:
        """Take world ``i``'s arrays from the shared model (just written by ``ModelRandomizer.apply``)."""
        for f, a in self.arrays.items():
            a[i] = getattr(self.model, f)
        self.gravity[i] = self.model.opt.gravity
        self.loaded = i

    def load(self, i: int) -> mujoco.MjModel:
        """The shared model holding world ``i``'s arrays."""
        if self.loaded != i:
            m = self.model
            for f, a in self.arrays.items():
                getattr(m, f)[...] = a[i]
            m.opt.gravity[:] = self.gravity[i]
            self.loaded = i
        return self.model


class ModelRandomizer:
    """Holds the nominal values of one compiled model and writes episode parameters into it."""

    def __init__(self, model: mujoco.MjModel, centre_inertia: np.ndarray, com_offset: np.ndarray) -> None:
        self.body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.OBJECT_BODY)
        self.geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, C.OBJECT_GEOM)
        if self.body < 0 or self.geom < 0:
            raise ValueError("model has no object body/geom")
        self.mass0 = float(model.body_mass[self.body])
        self.centre_inertia0 = np.asarray(centre_inertia, dtype=float)
        self.com0 = np.asarray(com_offset, dtype=float)
        self.friction0 = float(model.geom_friction[self.geom, 0])
        obj_dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, C.OBJECT_JOINT)]
        self.hand_dofs = np.array([i for i in range(model.nv) if not (obj_dof <= i < obj_dof + 6)])
        self.damping0 = model.dof_damping[self.hand_dofs].copy()
        self.gravity0 = model.opt.gravity.copy()
        # Pitfall 1: with the CoM at the body origin at compile time, kinematics ignores body_ipos.
        model.body_sameframe[self.body] = 0
        model.geom_priority[self.geom] = max(1, int(model.geom_priority[self.geom]))

    def nominal(self) -> EpisodeParams:
        return EpisodeParams(
            mass=self.mass0,
            com=self.com0.copy(),
            friction=self.friction0,
            damping=self.damping0.copy(),
            gravity=self.gravity0.copy(),
            push_prob=0.0,
        )

    def sample(self, cfg: TaskConfig, rng: np.random.Generator) -> EpisodeParams:
        """Draw one episode's parameters; switched-off items keep their nominal value and draw nothing."""
        p = self.nominal()
        if cfg.randomize_mass:
            p.mass = self.mass0 * rng.uniform(*cfg.mass_range)
        if cfg.randomize_com:
            p.com = self.com0 + rng.uniform(-cfg.com_range, cfg.com_range, 3)
        if cfg.randomize_friction:
            p.friction = self.friction0 * rng.uniform(*cfg.friction_range)
        if cfg.randomize_damping:
            lo, hi = np.log(cfg.damping_range[0]), np.log(cfg.damping_range[1])
            p.damping = self.damping0 * np.exp(rng.uniform(lo, hi, self.damping0.shape))
        if cfg.gravity_noise:
            p.gravity = self.gravity0 + rng.normal(0.0, cfg.gravity_noise_std, 3)
        if cfg.random_forces:
            lo, hi = np.log(cfg.force_prob_range[0]), np.log(cfg.force_prob_range[1])
            p.push_prob = float(np.exp(rng.uniform(lo, hi)))
        return p

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, p: EpisodeParams) -> None:
        """Write ``p`` into ``model`` and refresh derived constants (clobbers ``data``'s state)."""
        b = self.body
        scale = p.mass / self.mass0
        vals, quat = com_inertia(self.centre_inertia0 * scale, p.mass, p.com)
        model.body_mass[b] = p.mass
        model.body_ipos[b] = p.com
        model.body_iquat[b] = quat
        model.body_inertia[b] = vals
        model.geom_friction[self.geom, 0] = p.friction
        model.dof_damping[self.hand_dofs] = p.damping
        model.opt.gravity[:] = p.gravity
        mujoco.mj_setConst(model, data)
