"""The force colour scale shared by the recorded episodes and the viewer."""

from __future__ import annotations

import numpy as np

INACTIVE_RGBA = (0.45, 0.45, 0.45, 0.25)
"""A region that this configuration does not sense: faint grey."""


def force_rgb(magnitude: np.ndarray | float, full_n: float) -> np.ndarray:
    """RGB in [0, 1], ``[..., 3]``: blue-grey at 0 N, yellow at ``full_n / 2``, red at ``full_n``
    and above."""
    s = np.clip(np.asarray(magnitude, dtype=np.float64) / full_n, 0.0, 1.0)
    lo = s < 0.5
    u = np.where(lo, s / 0.5, (s - 0.5) / 0.5)
    r = np.where(lo, 0.55 + 0.45 * u, 1.0)
    g = np.where(lo, 0.65 + 0.2 * u, 0.85 * (1 - u))
    b = np.where(lo, 0.8 * (1 - u), 0.0)
    return np.stack([r, g, b], axis=-1)
