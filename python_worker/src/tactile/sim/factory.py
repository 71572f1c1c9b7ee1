"""Build a run's batched environment: ``make_batch_env`` picks the physics by ``task.physics``
(``"mujoco"``: MuJoCo's C engine, ``tactile.sim.physics_c``; ``"warp"``: MuJoCo Warp,
``tactile.sim.physics_warp``, imported only when asked for) and gives it to
``tactile.sim.env.TactileBatchEnv``, which holds it as a part."""

from __future__ import annotations

from typing import Any

from tactile.shared.settings import not_a_choice
from tactile.sim import task as T
from tactile.sim.env import TactileBatchEnv
from tactile.sim.physics import Physics, PhysicsLoader, PhysicsSetup
from tactile.sim.physics_c import MujocoPhysics


def _warp(setup: PhysicsSetup, **options: Any) -> Physics:
    from tactile.sim.physics_warp import WarpPhysics

    return WarpPhysics(setup, **options)


def physics_loader(name: str, **options: Any) -> PhysicsLoader:
    """The physics called ``name`` (``task.physics``), built with ``options`` (``WarpPhysics``'s
    ``nconmax``, ``njmax``; the C engine takes none)."""
    if name == "mujoco":
        if options:
            raise ValueError(f"task.physics = 'mujoco' takes no physics options, got {sorted(options)}")
        return MujocoPhysics
    if name == "warp":
        return lambda setup: _warp(setup, **options)
    raise not_a_choice("task", "physics", name)


def make_batch_env(
    object_spec: dict[str, Any],
    regions: list[str],
    tactile_slots: int,
    num_envs: int,
    seed: int,
    task: T.TaskConfig | dict[str, Any] | None = None,
    **physics_options: Any,
) -> TactileBatchEnv:
    """Build the batched environment of one run (``object_spec`` is the run spec's ``object``,
    ``task`` its settings or overrides of the defaults) on the physics ``task.physics`` names."""
    cfg = task if isinstance(task, T.TaskConfig) else T.TaskConfig.from_overrides(task)
    return TactileBatchEnv(object_spec, regions, tactile_slots, num_envs, seed, cfg, physics=physics_loader(cfg.physics, **physics_options))
