"""What the benchmarks share: repeated timings summarised with their spread, the JSON line a
benchmark prints for ``tactile bench``, and progress lines."""

from __future__ import annotations

import json
import statistics
import sys
from typing import Any


def spread(values: list[float], digits: int = 3) -> dict[str, float]:
    """Median, minimum and maximum of repeated measurements."""
    return {"median": round(statistics.median(values), digits), "min": round(min(values), digits), "max": round(max(values), digits)}


def emit(figures: dict[str, Any]) -> None:
    """Print ``figures`` as one JSON object on stdout (what ``tactile bench`` reads)."""
    json.dump(figures, sys.stdout)
    sys.stdout.write("\n")
    sys.stdout.flush()


def log(text: str) -> None:
    """A progress line on stderr."""
    print(text, file=sys.stderr, flush=True)
