"""Variance you can buy down: how much seed-to-seed spread each way of scoring and comparing runs
leaves, measured on finished sweep stores.

For every store (``results/<sweep>``) and every cell (regime, configuration) with two or more seeds
this scores each run four ways:

- ``tail``: the report's default score, the mean consecutive successes over the last 25 % of
  training (``result.json``'s ``score``);
- ``last10``: the mean over the last 10 % of epochs only;
- ``auc``: the mean over every epoch (area under the curve per epoch);
- ``eval``: the mean consecutive successes of the evaluation episodes recorded at the end
  (``eval.jsonl``; ``budget.eval_episodes`` of them).

and prints, per score: the pooled coefficient of variation over seeds (pooled sd / mean), and for
every configuration against B1 of its regime the standard error of the difference unpaired
(``sqrt(s1^2/n1 + s2^2/n2)``) and paired by seed (``sd(d)/sqrt(n)``), both as a share of the mean
score, and how many seeds the unpaired comparison needs to match the paired one's standard error.
A second store with the same task and a different budget (e.g. more envs for fewer epochs) is
compared on the ``tail`` score's pooled coefficient of variation, with a bootstrap interval of the
ratio (seeds resampled within cells). Five seeds estimate a standard deviation to within about
+-40 % (95 %): read small differences between these figures as no difference.

    .tactile/venv/bin/python python_worker/benchmarks/variance.py results/touch-regimes [results/touch-regimes-wide] [--markdown]
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from tactile.shared.runfolder import RunPaths

SCORES = ("tail", "last10", "auc", "eval")


def run_scores(run: Path) -> tuple[dict[str, Any], dict[str, float]] | None:
    """``(spec, {score kind: value})`` of a finished run folder, or ``None``."""
    paths = RunPaths(run)
    if not (paths.spec.is_file() and paths.result.is_file() and paths.metrics.is_file()):
        return None
    spec = json.loads(paths.spec.read_text())
    result = json.loads(paths.result.read_text())
    rows = [json.loads(line) for line in paths.metrics.read_text().splitlines() if line.strip()]
    curve = np.array([r["consecutive_successes"] for r in rows], dtype=float)
    n = len(curve)
    out = {
        "tail": float(result["score"]),
        "last10": float(curve[-max(1, n // 10) :].mean()),
        "auc": float(curve.mean()),
    }
    evals = run / "eval.jsonl"
    if evals.is_file():
        last = [json.loads(line) for line in evals.read_text().splitlines() if line.strip()][-1]
        out["eval"] = float(np.mean([e["consecutive_successes"] for e in last["episodes"]]))
    return spec, out


def cells(store: Path) -> dict[tuple[str, str], dict[int, dict[str, float]]]:
    """``{(regime, label): {seed: scores}}`` of a store's finished runs."""
    out: dict[tuple[str, str], dict[int, dict[str, float]]] = defaultdict(dict)
    for d in sorted((store / "runs").iterdir()):
        got = run_scores(d)
        if got is None:
            continue
        spec, scores = got
        out[(spec.get("regime") or "-", spec["config"]["label"])][int(spec["seed"])] = scores
    return out


def pooled_cv(table: dict[tuple[str, str], dict[int, dict[str, float]]], kind: str) -> tuple[float, float, int]:
    """Pooled seed sd over cells with two or more seeds, the mean of every score, and the df."""
    ss, df, everything = 0.0, 0, []
    for by_seed in table.values():
        v = [s[kind] for s in by_seed.values() if kind in s]
        everything += v
        if len(v) >= 2:
            ss += float(np.var(v, ddof=1)) * (len(v) - 1)
            df += len(v) - 1
    mean = float(np.mean(everything)) if everything else math.nan
    return (math.sqrt(ss / df) if df else math.nan), mean, df


def comparisons(table: dict[tuple[str, str], dict[int, dict[str, float]]], kind: str) -> list[dict[str, Any]]:
    """Every configuration against B1 of its regime: gain, unpaired and paired standard errors."""
    out = []
    for (regime, label), by_seed in sorted(table.items()):
        b1 = table.get((regime, "B1"))
        if label == "B1" or not b1:
            continue
        a = {s: v[kind] for s, v in by_seed.items() if kind in v}
        b = {s: v[kind] for s, v in b1.items() if kind in v}
        common = sorted(set(a) & set(b))
        if len(a) < 2 or len(b) < 2 or len(common) < 2:
            continue
        va, vb = np.array(list(a.values())), np.array(list(b.values()))
        d = np.array([a[s] - b[s] for s in common])
        se_u = math.sqrt(va.var(ddof=1) / len(va) + vb.var(ddof=1) / len(vb))
        se_p = float(d.std(ddof=1)) / math.sqrt(len(d))
        corr = float(np.corrcoef([a[s] for s in common], [b[s] for s in common])[0, 1]) if len(common) >= 3 else math.nan
        out.append({"regime": regime, "label": label, "gain": float(d.mean()), "se_unpaired": se_u, "se_paired": se_p, "seeds": len(common), "corr": corr})
    return out


def bootstrap_cv_ratio(a: dict, b: dict, kind: str, reps: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % percentile interval of pooled-CV(b) / pooled-CV(a), seeds resampled within cells."""
    rng = np.random.default_rng(seed)

    def draw(table: dict) -> dict:
        out = {}
        for key, by_seed in table.items():
            seeds = list(by_seed)
            out[key] = {i: by_seed[seeds[j]] for i, j in enumerate(rng.integers(0, len(seeds), len(seeds)))}
        return out

    ratios = []
    for _ in range(reps):
        sa, ma, _ = pooled_cv(draw(a), kind)
        sb, mb, _ = pooled_cv(draw(b), kind)
        if sa > 0 and ma > 0 and mb > 0:
            ratios.append((sb / mb) / (sa / ma))
    lo, hi = np.percentile(ratios, [2.5, 97.5])
    return float(lo), float(hi)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("stores", nargs="+", type=Path)
    ap.add_argument("--markdown", action="store_true", help="print Markdown tables")
    args = ap.parse_args()
    first = cells(args.stores[0])
    md = args.markdown
    print(f"store {args.stores[0]}: {sum(len(v) for v in first.values())} finished runs in {len(first)} cells")
    print("| score | pooled sd | mean | CV | df |" if md else f"{'score':<8} {'pooled sd':>9} {'mean':>7} {'CV':>6} {'df':>4}")
    if md:
        print("|---|---|---|---|---|")
    for kind in SCORES:
        sd, mean, df = pooled_cv(first, kind)
        row = (kind, f"{sd:.3f}", f"{mean:.3f}", f"{sd / mean:.2f}" if mean else "-", str(df))
        print("| " + " | ".join(row) + " |" if md else f"{row[0]:<8} {row[1]:>9} {row[2]:>7} {row[3]:>6} {row[4]:>4}")
    print()
    head = ("score", "regime", "config - B1", "gain", "SE unpaired", "SE paired", "seed corr", "unpaired seeds for the paired SE")
    print("| " + " | ".join(head) + " |" if md else "  ".join(f"{h:>12}" for h in head))
    if md:
        print("|" + "---|" * len(head))
    for kind in SCORES:
        _, mean, _ = pooled_cv(first, kind)
        for c in comparisons(first, kind):
            factor = (c["se_unpaired"] / c["se_paired"]) ** 2 * c["seeds"] if c["se_paired"] > 0 else math.inf
            crow = (
                kind,
                c["regime"],
                c["label"],
                f"{c['gain']:+.3f}",
                f"{c['se_unpaired']:.3f} ({100 * c['se_unpaired'] / mean:.0f} %)",
                f"{c['se_paired']:.3f} ({100 * c['se_paired'] / mean:.0f} %)",
                f"{c['corr']:+.2f}",
                f"{factor:.1f}",
            )
            print("| " + " | ".join(crow) + " |" if md else "  ".join(f"{x:>12}" for x in crow))
    for other in args.stores[1:]:
        second = cells(other)
        keys = set(second)
        same = {k: v for k, v in first.items() if k in keys}
        print()
        print(f"store {other} against the same cells of {args.stores[0]} ({', '.join(f'{g}/{label}' for g, label in sorted(keys))}):")
        for kind in SCORES:
            sa, ma, dfa = pooled_cv(same, kind)
            sb, mb, dfb = pooled_cv(second, kind)
            if not (sa > 0 and sb > 0 and ma > 0 and mb > 0):
                continue
            lo, hi = bootstrap_cv_ratio(same, second, kind)
            print(
                f"  {kind:<7} CV {sa / ma:.2f} (mean {ma:.2f}, {dfa} df) against {sb / mb:.2f} (mean {mb:.2f}, {dfb} df): "
                f"ratio {(sb / mb) / (sa / ma):.2f} [{lo:.2f}, {hi:.2f}]"
            )


if __name__ == "__main__":
    main()
