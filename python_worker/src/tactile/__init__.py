"""tactile: where a robot hand needs touch.

The worker side of the project: the Gymnasium-Robotics Shadow Hand with 19 six-axis contact
regions (``tactile.scene``, ``tactile.sensors``), the in-hand manipulation task
(``tactile.task``), batched environments (``tactile.env``) and PPO-LSTM training
(``tactile.train``). Shared definitions (regions, objects, run specs, the worker protocol) come
from the Rust core through ``tactile.core``.
"""

__version__ = "0.1.0"
