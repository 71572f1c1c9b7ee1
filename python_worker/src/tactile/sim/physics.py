"""The physics of a batch of worlds, as the environment sees it: one interface, two engines.

``tactile.sim.env.TactileBatchEnv`` holds one ``Physics`` and never asks which engine it is;
``tactile.sim.factory`` picks it by ``task.physics`` (as MuJoCo Playground picks its backend by a
config value): ``"mujoco"`` is ``tactile.sim.physics_c.MujocoPhysics`` (MuJoCo's C engine, one
``MjData`` per world, float64 numpy), ``"warp"`` is ``tactile.sim.physics_warp.WarpPhysics`` (MuJoCo
Warp, every world in one batched ``mujoco_warp.Data``, float32 torch tensors on the Warp device).

A physics owns the worlds' state and the namespace the task state lives in (where the task's arrays
are allocated, where per-step noise is drawn), and it reads the region wrenches from its sensors
(``tactile.sim.sensors.TouchReader``). The shared host model and every world's randomised
parameters (``tactile.sim.randomize.WorldParams``) are the environment's; a physics is told when a
world's parameters change (``params_changed``) and loads them where it steps.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import mujoco
import numpy as np

from tactile.shared.xp import Array, Draws
from tactile.sim.randomize import WorldParams
from tactile.sim.sensors import TouchReader

ALL = slice(None)
"""Every world, as an index of the physics and task arrays (a view, not a copy)."""


@dataclass(frozen=True)
class PhysicsSetup:
    """What every physics is built from."""

    model: mujoco.MjModel
    """The compiled scene, shared by every world."""
    num_envs: int
    worlds: WorldParams
    """Every world's randomised parameters (the environment writes them; ``load(i)`` puts world ``i``'s into ``model``)."""
    reader: TouchReader
    """How the region wrenches are read (``task.touch``)."""
    substeps: int
    """Physics steps per control step."""
    average_touch: bool
    """Region wrenches averaged over the control step's physics steps (``task.tactile_average``)."""
    device_name: str
    """``task.device`` (``cpu`` or ``cuda``): where a device backend steps."""
    object_body: int
    """The object's body: where the pushes are applied."""
    target_mocap: int
    """The goal's mocap body."""


class StepInputs(NamedTuple):
    """What the task gives the physics of every world, in the task's namespace."""

    ctrl: Array
    """``[N, nu]`` actuator targets."""
    push: Array
    """``[N, 3]`` force on the object's centre of mass, N."""
    goal_pos: Array
    """``[N, 3]`` the goal's mocap position."""
    goal_quat: Array
    """``[N, 4]`` the goal's mocap orientation (wxyz)."""


class Physics(Protocol):
    """The worlds' physics (see the module doc). ``qpos`` .. ``site_xmat`` are ``[N, ...]`` arrays in
    the task's namespace, current after ``finish_resets``, ``step`` and ``set_state``; they are the
    same objects for the physics' lifetime."""

    num_envs: int
    qpos: Array
    qvel: Array
    xpos: Array
    sensordata: Array
    site_xpos: Array
    site_xmat: Array
    """``[N, nsite, 9]``."""

    # -- the task's namespace
    def zeros(self, shape: tuple[int, ...], dtype: str = "float64") -> Array:
        """Zeros where the task state lives (``float64`` is the physics' float type)."""
        ...

    def asarray(self, a: np.ndarray) -> Array:
        """A host array where the task state lives (a copy; floats as the physics' float type)."""
        ...

    def actions(self, actions: Any) -> Array:
        """The policy's actions (numpy or torch) where the task state lives."""
        ...

    def index(self, idx: np.ndarray) -> Any:
        """Host indices as an index of the task arrays."""
        ...

    def draws(self, rng: np.random.Generator, seed: int) -> Draws:
        """Where the per-step noise comes from (``rng`` is the batch's host generator)."""
        ...

    # -- resets
    def params_changed(self, i: int) -> None:
        """World ``i``'s parameters in ``worlds`` have changed."""
        ...

    def write_goals(self, idx: np.ndarray, goal_pos: Array, goal_quat: Array) -> None:
        """The goals of the worlds ``idx`` (host indices; rows of the ``[N, ...]`` arrays) into their mocap body."""
        ...

    def reset_world(self, i: int, qpos: np.ndarray, ctrl: np.ndarray) -> None:
        """World ``i`` at the start of an episode: physics reset, positions ``qpos``, controls ``ctrl``."""
        ...

    def finish_resets(self, idx: np.ndarray, inputs: StepInputs) -> None:
        """The derived quantities (kinematics, sensors) of the worlds ``idx`` just reset."""
        ...

    # -- stepping and sensing
    def step(self, inputs: StepInputs) -> Array:
        """``substeps`` physics steps of every world under ``inputs``; the region wrenches ``[N, 19, 6]``
        after it (averaged over the steps under ``average_touch``)."""
        ...

    def region_wrench(self, idx: Any) -> Array:
        """``[len(idx), 19, 6]`` region wrenches of the worlds ``idx`` (``ALL`` or host indices) now."""
        ...

    # -- checkpoints and frames
    def get_state(self) -> np.ndarray:
        """``[N, mj_stateSize(mjSTATE_INTEGRATION)]``: every world's state in MuJoCo's own layout
        (the same on every backend)."""
        ...

    def set_state(self, phys: np.ndarray) -> None:
        """Every world from ``get_state``'s output (parameters already set), forwarded."""
        ...

    def frame_data(self, i: int) -> mujoco.MjData:
        """A host ``MjData`` holding world ``i`` now, with its kinematics computed."""
        ...

    def world(self, i: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The shared host model holding world ``i``'s parameters, and a host ``MjData`` of world ``i``."""
        ...


PhysicsLoader = Callable[[PhysicsSetup], Physics]
"""Builds a physics from its setup (``tactile.sim.factory.physics_loader`` picks one)."""
