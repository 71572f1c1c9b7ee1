"""Per-epoch metrics (``metrics.jsonl``, append-only, crash safe). The run's score is computed by the
core (``core.curve_summary``), as the report computes it.

One JSON object per line, flushed and fsynced as it is written. On resume the lines beyond the
checkpoint's epoch are dropped (atomically), so a resumed run's file equals an uninterrupted one.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from tactile.shared.fsio import atomic_write_text


def clean(value: Any) -> Any:
    """JSON-safe copy: non-finite floats become ``None``, numpy/torch scalars become numbers."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return value
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value


def successes_curve(rows: list[dict[str, Any]], source: Path) -> list[float]:
    """The consecutive-successes curve of ``rows`` (metrics lines in epoch order). An epoch whose
    value is absent, null (a non-finite number written by :func:`clean`) or not a number is an error
    that names the epochs: a missing value is not a zero."""
    missing = []
    curve = []
    for r in rows:
        v = r.get("consecutive_successes")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            missing.append(str(r.get("epoch")))
        else:
            curve.append(float(v))
    if missing:
        shown = ", ".join(missing[:5]) + (", ..." if len(missing) > 5 else "")
        raise ValueError(
            f"{source}: consecutive_successes is missing (absent, null or not a number) at {len(missing)} epoch(s): {shown};"
            " the run's score is not computed from a curve with holes (check the run's log for a non-finite loss or success count)"
        )
    return curve


class MetricsLog:
    """``metrics.jsonl`` of a run."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def append(self, record: dict[str, Any]) -> None:
        """Append one line, flushed and fsynced."""
        line = json.dumps(clean(record), allow_nan=False, separators=(",", ":"))
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())

    def read(self) -> list[dict[str, Any]]:
        """Every line's record. A torn last line (a crash while it was written: not JSON) is skipped;
        any other line that is not a JSON object with an ``epoch`` is a ``ValueError`` naming the file
        and the line, so that a resume never rewrites the file without it."""
        if not self.path.exists():
            return []
        lines = self.path.read_text(encoding="utf-8").splitlines()
        out = []
        for number, line in enumerate(lines, start=1):
            try:
                rec = json.loads(line)
            except json.JSONDecodeError as e:
                if number == len(lines):
                    break
                raise ValueError(f"{self.path}:{number}: not a JSON line ({e.msg}); only a torn last line is skipped") from e
            if not isinstance(rec, dict) or "epoch" not in rec:
                raise ValueError(f"{self.path}:{number}: not a metrics record (a JSON object with an `epoch`)")
            out.append(rec)
        return out

    def truncate_after(self, epoch: int) -> int:
        """Keep the lines of epochs ``1..epoch`` (first occurrence each), atomically; returns how many."""
        seen: set[int] = set()
        keep = []
        for rec in self.read():
            e = int(rec["epoch"])
            if e <= epoch and e not in seen:
                seen.add(e)
                keep.append(rec)
        keep.sort(key=lambda r: r["epoch"])
        text = "".join(json.dumps(r, allow_nan=False, separators=(",", ":")) + "\n" for r in keep)
        atomic_write_text(self.path, text)
        return len(keep)
