"""``from tactile import analysis``: the sweep analysis from Python (the report's numbers, computed
by the Rust crate ``tactile-analysis``; ``tactile.shared.analysis``), and a store's runs and
learning curves as one table.

Example::

    from tactile import analysis
    df = analysis.runs_table("results/touch-regimes")   # pandas when installed, else rows
    rep = analysis.report("results/touch-regimes", bootstrap=1000)
    analysis.config_table(rep)
"""

from __future__ import annotations

import json
from os import PathLike
from pathlib import Path
from typing import Any

from tactile.shared.analysis import (
    best_table,
    config_table,
    curves,
    importance,
    importance_from_csv,
    read_scores_csv,
    region_table,
    report,
    score,
    smooth,
)
from tactile.shared.runfolder import RunPaths

__all__ = [
    "runs_table",
    "report",
    "importance",
    "read_scores_csv",
    "importance_from_csv",
    "smooth",
    "score",
    "region_table",
    "config_table",
    "best_table",
    "curves",
]

RUN_COLUMNS = ("run_id", "label", "config_id", "regions", "object", "seed", "regime", "score", "score_kind")
"""The columns every row carries about its run (then the epoch's ``metrics.jsonl`` fields)."""


def _rows(store: Path, metrics: bool) -> list[dict[str, Any]]:
    runs = store / "runs"
    if not runs.is_dir():
        raise FileNotFoundError(f"{store} is not a sweep store (no runs/ folder); pass the folder `tactile run` created, e.g. results/<sweep>")
    out: list[dict[str, Any]] = []
    for d in sorted(p for p in runs.iterdir() if p.is_dir()):
        paths = RunPaths(d)
        try:
            spec = json.loads(paths.spec.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue  # not a run folder (tactile status --verify says why)
        result: dict[str, Any] = {}
        if paths.result.is_file():
            try:
                result = json.loads(paths.result.read_text(encoding="utf-8"))
            except ValueError:
                result = {}
        run = {
            "run_id": spec.get("run_id", d.name),
            "label": spec["config"]["label"],
            "config_id": spec["config"]["id"],
            "regions": "+".join(spec["config"]["regions"]),
            "object": spec["object"]["name"],
            "seed": spec["seed"],
            "regime": spec.get("regime"),
            "score": result.get("score"),
            "score_kind": result.get("score_kind"),
        }
        if not metrics:
            out.append(run)
            continue
        lines = paths.metrics.read_text(encoding="utf-8").splitlines() if paths.metrics.is_file() else []
        for i, line in enumerate(lines):
            try:
                rec = json.loads(line)
            except ValueError:
                if i == len(lines) - 1:
                    break  # a torn last line: what a killed writer leaves
                raise ValueError(f"{paths.metrics}:{i + 1}: not JSON") from None
            out.append({**run, **rec})
    return out


def runs_table(store: str | PathLike[str], metrics: bool = True, frame: str = "auto") -> Any:
    """Every run of a store with its score, and with ``metrics=True`` one row per run and epoch
    (every ``metrics.jsonl`` field: ``epoch``, ``consecutive_successes``, ``episode_return``, the
    losses, ...). ``frame``: ``"pandas"``, ``"polars"``, ``"rows"`` (a list of dicts), or
    ``"auto"`` (pandas when installed, else polars, else rows)."""
    rows = _rows(Path(store), metrics)
    kinds = ("pandas", "polars") if frame == "auto" else (frame,)
    for kind in kinds:
        if kind == "rows":
            return rows
        try:
            if kind == "pandas":
                import pandas

                return pandas.DataFrame(rows)
            if kind == "polars":
                import polars

                return polars.DataFrame(rows)
        except ImportError:
            if frame != "auto":
                raise
            continue
        raise ValueError(f"frame must be auto, pandas, polars or rows, not {frame!r}")
    return rows
