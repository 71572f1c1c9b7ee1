"""The sweep analysis from Python: scores, convergence speed, region importance with intervals,
as plain tables (lists of dicts, numpy arrays) a notebook can use without pandas.

The numbers are computed by the Rust crate ``tactile-analysis`` through ``tactile._core``, so
they are exactly those of ``tactile report`` and ``tactile importance``.

Example::

    from tactile.shared import analysis
    rep = analysis.report("results/tennis-5of19", bootstrap=1000)
    rows = analysis.region_table(rep)           # one dict per region and experiment
    curves = analysis.curves(rep)               # mean and band per chosen configuration
    imp = analysis.importance([{"regions": ["THdis", "FFdis"], "seed": 0, "score": 21.3}, ...])
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from os import PathLike
from typing import Any

import numpy as np

from tactile import _core

__all__ = [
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


def _options(**kw: Any) -> str:
    return json.dumps({k: v for k, v in kw.items() if v is not None})


def report(
    path: str | PathLike[str],
    *,
    window: int | None = None,
    score: str | None = None,
    bootstrap: int | None = None,
    top_k: int | None = None,
    seed: int | None = None,
    curves: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Everything ``tactile report`` computes for a store (or a folder of stores), as a dict
    (the content of ``report.json``). ``score`` is ``"tail"`` (the default), ``"mean"``,
    ``"final"`` or ``"auc"`` (see :func:`score`). Raises ``ValueError`` for a path that holds no store or no finished runs."""
    opts = _options(window=window, score=score, bootstrap=bootstrap, top_k=top_k, seed=seed, curves=list(curves) if curves else None)
    return json.loads(_core.analysis_report_json(str(path), opts))


def importance(
    runs: Iterable[dict[str, Any]], *, bootstrap: int | None = None, top_k: int | None = None, seed: int | None = None
) -> dict[str, Any]:
    """Both estimators on runs ``{"regions": [...], "seed": int, "score": float}`` (one object).
    Returns ``{"importance": {"study": ..., "additive": ...}, "configs": [...]}``."""
    clean = [{"regions": list(r["regions"]), "seed": int(r.get("seed", 0)), "score": float(r["score"])} for r in runs]
    return json.loads(_core.analysis_importance_json(json.dumps(clean), _options(bootstrap=bootstrap, top_k=top_k, seed=seed)))


def read_scores_csv(path: str | PathLike[str]) -> list[dict[str, Any]]:
    """Rows of a scores CSV (``config,object,seed,score``); ``ValueError`` names a bad line."""
    return json.loads(_core.analysis_read_scores_csv(str(path)))


def importance_from_csv(path: str | PathLike[str], **kw: Any) -> dict[str, dict[str, Any]]:
    """``tactile importance`` from Python: one :func:`importance` result per object."""
    rows = read_scores_csv(path)
    out: dict[str, dict[str, Any]] = {}
    for obj in sorted({r["object"] for r in rows}):
        out[obj] = importance([r for r in rows if r["object"] == obj and r["regions"]], **kw)
    return out


def smooth(values: Sequence[float], window: int = 50) -> np.ndarray:
    """Trailing moving average (window clipped at the start), as the report smooths curves."""
    return np.asarray(_core.analysis_smooth([float(v) for v in values], int(window)))


def score(values: Sequence[float], window: int = 50, kind: str | None = None) -> float | None:
    """A curve's score as the core computes it: ``tail`` (the default: the mean over the last
    quarter of training), ``mean`` (the earlier default: mean of the smoothed curve), ``final`` (last
    smoothed value) or ``auc`` (area under the smoothed curve); see docs/analysis.md."""
    return _core.analysis_score([float(v) for v in values], int(window), kind)


def _imp(exp_or_result: dict[str, Any]) -> dict[str, Any] | None:
    return exp_or_result.get("importance")


def region_table(result: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per region (and experiment, for a report): the study's mean score and normalised
    value with its interval, the additive effect with its interval, P(top k) and rank.
    Accepts the output of :func:`report` or of :func:`importance`."""
    blocks = [(e["name"], e.get("importance")) for e in result["experiments"]] if "experiments" in result else [("", result.get("importance"))]
    rows = []
    for name, imp in blocks:
        if not imp:
            continue
        study, add = imp["study"], imp["additive"]
        for i, r in enumerate(add["regions"]):
            sci = study["normalised_ci"][i]
            rows.append(
                {
                    "experiment": name,
                    "region": r["region"],
                    "study_mean": study["mean_score"][i],
                    "study_normalised": study["normalised"][i],
                    "study_lo": sci[0] if sci else None,
                    "study_hi": sci[1] if sci else None,
                    "effect": r["effect"],
                    "effect_lo": r["ci"][0] if r["ci"] else None,
                    "effect_hi": r["ci"][1] if r["ci"] else None,
                    "normalised": r["normalised"],
                    "p_top_k": r["p_top_k"],
                    "rank": r["rank"],
                    "estimable": r["estimable"],
                }
            )
    return rows


def config_table(rep: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per configuration and experiment of a report: score, interval, convergence speed."""
    rows = []
    for e in rep["experiments"]:
        for c in e["configs"]:
            ci = c["score_ci"]
            rows.append(
                {
                    "experiment": e["name"],
                    "label": c["label"],
                    "regions": "+".join(c["regions"]),
                    "runs": c["runs"],
                    "score": c["score"],
                    "score_lo": ci[0] if ci else None,
                    "score_hi": ci[1] if ci else None,
                    "epochs_to_baseline": c["epochs_to_baseline"],
                    "share_to_baseline": c["share_to_baseline"],
                    "speedup": c["speedup"],
                    "speedup_lo": c["speed"]["ci"][0] if c["speed"] and c["speed"]["ci"] else None,
                    "speedup_hi": c["speed"]["ci"][1] if c["speed"] and c["speed"]["ci"] else None,
                    "speedup_below": c["speed"]["speedup_below"] if c["speed"] else None,
                    "epochs_to_target": c["speed"]["epochs_to_target"] if c["speed"] else None,
                    "speedup_study": c["speedup_study"],
                    "p_improvement": c["improvement_over_b1"]["p"] if c["improvement_over_b1"] else None,
                }
            )
    return rows


def best_table(result: dict[str, Any], n: int = 10) -> list[dict[str, Any]]:
    """The best configurations (of a report's experiments or an :func:`importance` result)."""
    blocks = [(e["name"], e["best"]) for e in result["experiments"]] if "experiments" in result else [("", result["configs"])]
    rows = []
    for name, best in blocks:
        for b in best[:n]:
            rows.append({"experiment": name, "regions": "+".join(b["regions"]), "runs": b["runs"], "score": b["mean"], "lo": b["ci"][0] if b["ci"] else None, "hi": b["ci"][1] if b["ci"] else None, "predicted": b["predicted"]})
    return rows


def curves(rep: dict[str, Any]) -> list[dict[str, Any]]:
    """The chosen configurations' learning curves: ``{"experiment", "label", "seeds", "epoch",
    "mean", "lo", "hi"}`` with numpy arrays (``lo``/``hi`` are ``None`` with one seed)."""
    out = []
    for e in rep["experiments"]:
        for c in e["curves"]:
            mean = np.asarray(c["mean"])
            band = c["band"]
            out.append(
                {
                    "experiment": e["name"],
                    "label": c["label"],
                    "seeds": c["seeds"],
                    "epoch": np.arange(1, len(mean) + 1),
                    "mean": mean,
                    "lo": np.asarray(band[0]) if band else None,
                    "hi": np.asarray(band[1]) if band else None,
                }
            )
    return out
