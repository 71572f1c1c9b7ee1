"""TensorBoard event files beside ``metrics.jsonl``: every numeric field of every epoch's line, as
a scalar at step = epoch, under ``<run>/tensorboard/<label>_<object>_s<seed>/``, so that
``tensorboard --logdir results/<sweep>`` overlays a sweep's curves by configuration, object and
seed. ``metrics.jsonl`` stays the record the report reads; these are a view of it.

A resumed run purges the events after its checkpoint's epoch (TensorBoard's ``purge_step``), as
``metrics.jsonl`` drops its lines after it, so no epoch appears twice. Without the ``tensorboard``
package the run trains on with a warning and writes no events.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Any


def run_name(label: str, obj: str, seed: int) -> str:
    """``<label>_<object>_s<seed>`` with anything but letters, digits, ``-`` and ``.`` as ``_``."""
    return re.sub(r"[^A-Za-z0-9.\-]+", "_", f"{label}_{obj}_s{seed}")


class TensorBoardLog:
    """One run's event files."""

    def __init__(self, directory: Path, name: str, resumed_after: int | None) -> None:
        self._w: Any = None
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError as e:  # the package is pinned; a hand-made environment may lack it
            print(f"warning: no TensorBoard event files ({e})", file=sys.stderr)
            return
        purge = None if resumed_after is None else resumed_after + 1
        self._w = SummaryWriter(log_dir=str(directory / name), purge_step=purge, flush_secs=10**6)

    def append(self, record: dict[str, Any]) -> None:
        """The numeric fields of one epoch's metrics line, flushed."""
        if self._w is None:
            return
        step = int(record["epoch"])
        for key, value in record.items():
            if key != "epoch" and isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
                self._w.add_scalar(key, value, step)
        self._w.flush()

    def close(self) -> None:
        if self._w is not None:
            self._w.close()
            self._w = None
