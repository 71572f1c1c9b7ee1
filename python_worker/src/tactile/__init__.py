"""tactile: where a robot hand needs touch.

The worker side of the project: the Gymnasium-Robotics Shadow Hand with 19 six-axis contact
regions (``tactile.sim.scene``, ``tactile.sim.sensors``), the in-hand manipulation task
(``tactile.sim.task``), batched environments (``tactile.sim.env``, built by
``tactile.sim.factory``) and PPO-LSTM training (``tactile.learn.train``). Shared definitions
(regions, objects, run specs, the worker protocol) come from the Rust core through
``tactile.shared.core``.
"""


def __getattr__(name: str) -> str:
    """``tactile.__version__``: the Rust core's version (``tactile._core.VERSION``, the one a run
    records), read when asked for, so that ``import tactile`` works without the native module
    (``python -m tactile info`` reports it missing)."""
    if name == "__version__":
        from tactile import _core

        return str(_core.VERSION)
    raise AttributeError(f"module 'tactile' has no attribute {name!r}")
