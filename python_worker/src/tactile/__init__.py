"""tactile: where a robot hand needs touch.

The worker side of the project: the Gymnasium-Robotics Shadow Hand with 19 six-axis contact
regions (``tactile.sim.scene``, ``tactile.sim.sensors``), the in-hand manipulation task
(``tactile.sim.task``), batched environments (``tactile.sim.env``, built by ``tactile.sim.factory``) and PPO-LSTM training
(``tactile.learn.train``). Shared definitions (regions, objects, run specs, the worker protocol) come
from the Rust core through ``tactile.shared.core``.
"""

__version__ = "0.1.0"
