"""What a seed reproduces: the same run trained twice, and once with one thing of the computation
changed that leaves the task, the seed and the learner's settings as they are.

One configuration (``--regions``, none by default: B1) of a plan's task, learner, budget, first
object and first seed (``sweeps/quickstart.toml``, seed 0, by default) is trained three times, each
into its own store under ``--out``:

- ``a`` and ``b``: the same plan (the same run id), one after the other on this machine;
- ``threads``: the same plan with ``learner.torch_threads`` changed (``--threads``, default 2), which
  changes only the order in which torch sums floating-point numbers across threads.

It prints, per pair of runs, the first epoch whose metrics differ and the largest difference of
the consecutive successes and the episode return over the epochs, as a table and as one JSON line.
``a`` against ``b`` says whether training is deterministic on this machine and build; ``a`` against
``threads`` shows how far a change of summation order alone (as a different CPU type, BLAS or torch
build makes) carries a seeded run. A seed therefore reproduces only on the same CPU type, build
and thread count.

    .tactile/venv/bin/python python_worker/benchmarks/reproducibility.py [--plan sweeps/quickstart.toml] [--epochs 40] [--tactile target/release/tactile]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

from common import emit, log
from tactile.shared.runfolder import RunPaths

FIELDS = ("consecutive_successes", "episode_return")
"""Shown as the largest difference over the epochs."""
COMPARED = (*FIELDS, "actor_loss", "critic_loss", "entropy", "kl")
"""Any of these unequal makes an epoch differ (the losses show a change of summation order first)."""


def plan_text(base: dict[str, Any], regions: list[str], name: str, results_dir: Path, epochs: int, threads: int | None) -> str:
    """``base`` reduced to one configuration (``regions``), its first object and seed, named
    ``name``, stored under ``results_dir``, trained for ``epochs``, with ``torch_threads`` set
    when given."""
    sweep = {"name": name, "results_dir": str(results_dir), "seeds": base["sweep"].get("seeds", [0])[:1]}
    lines = [f"[sweep]\nname = {json.dumps(sweep['name'])}\nresults_dir = {json.dumps(sweep['results_dir'])}\nseeds = {sweep['seeds']}\n"]
    budget = dict(base.get("budget", {}), epochs=epochs, eval_episodes=0)
    lines.append("[budget]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in budget.items()))
    for table in ("task", "learner"):
        values = dict(base.get(table, {}))
        if table == "learner" and threads is not None:
            values["torch_threads"] = threads
        if values:
            lines.append(f"[{table}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in values.items()))
    obj = base["object"][0]
    lines.append("[[object]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in obj.items()))
    lines.append(f"[[config]]\nregions = {json.dumps(regions)}\n")
    return "\n".join(lines)


def train(tactile: list[str], plan: Path) -> Path:
    """Train ``plan`` and return its one run folder."""
    out = subprocess.run([*tactile, "run", str(plan), "--jobs", "1"], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{plan}: `tactile run` failed ({out.returncode}):\n{out.stderr[-2000:]}")
    base = tomllib.loads(plan.read_text())
    runs = sorted((Path(base["sweep"]["results_dir"]) / base["sweep"]["name"] / "runs").iterdir())
    if len(runs) != 1:
        sys.exit(f"{plan}: expected one run, found {len(runs)}")
    return runs[0]


def metrics(run: Path) -> list[dict[str, float]]:
    with RunPaths(run).metrics.open(encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def compare(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> dict[str, Any]:
    """The first epoch where any compared field differs, and the largest difference of each shown
    field over the epochs where both runs have it (an epoch with no finished episode has none)."""
    pairs = list(zip(a, b, strict=False))
    first = next((r["epoch"] for r, s in pairs if any(r.get(f) != s.get(f) for f in COMPARED)), None)
    largest = {f: max((abs(r[f] - s[f]) for r, s in pairs if r.get(f) is not None and s.get(f) is not None), default=0.0) for f in FIELDS}
    return {"epochs": len(pairs), "first_differing_epoch": first, "largest_difference": largest}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--plan", type=Path, default=Path("sweeps/quickstart.toml"))
    p.add_argument("--regions", default="", help="the configuration, comma-separated regions (none: B1)")
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--threads", type=int, default=2, help="torch_threads of the third run")
    p.add_argument("--out", type=Path, default=Path("results/reproducibility"))
    p.add_argument("--tactile", default="target/release/tactile", help="the tactile binary (or `cargo run --release --`)")
    p.add_argument("--keep", action="store_true", help="keep the stores of an earlier call (their finished runs are not trained again)")
    args = p.parse_args()
    base = tomllib.loads(args.plan.read_text())
    regions = [r for r in args.regions.split(",") if r]
    if args.out.exists() and not args.keep:
        shutil.rmtree(args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    tactile = args.tactile.split()
    curves: dict[str, list[dict[str, float]]] = {}
    for name, threads in (("a", None), ("b", None), ("threads", args.threads)):
        plan = args.out / f"{name}.toml"
        plan.write_text(plan_text(base, regions, "repro", args.out / name, args.epochs, threads))
        log(f"training {name} ({args.epochs} epochs{'' if threads is None else f', torch_threads = {threads}'})")
        curves[name] = metrics(train(tactile, plan))
    pairs = {"a-b (same run twice)": compare(curves["a"], curves["b"]), f"a-threads (torch_threads {args.threads})": compare(curves["a"], curves["threads"])}
    print(f"{'pair':<32} {'epochs':>6} {'first differing epoch':>22} {'largest diff: successes':>24} {'return':>10}")
    for pair, c in pairs.items():
        d = c["largest_difference"]
        first = "none" if c["first_differing_epoch"] is None else str(c["first_differing_epoch"])
        print(f"{pair:<32} {c['epochs']:>6} {first:>22} {d['consecutive_successes']:>24.3f} {d['episode_return']:>10.1f}")
    emit({"plan": str(args.plan), "regions": regions, "epochs": args.epochs, "pairs": pairs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
