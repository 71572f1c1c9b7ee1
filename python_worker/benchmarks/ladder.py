"""The learning ladder's evidence: learning curves of sweep stores beside the negative controls.

For each store (``results/<sweep>``, made by ``tactile run sweeps/ladder/<rung>.toml``) this prints
the consecutive-successes curve of every configuration, binned over ``--bin`` epochs: the mean over
seeds of the episodes that finished in the bin (each seed's bin is the mean of its episodes), with
the lowest and highest seed. Beside it, the same number for two policies that do not learn, played on
the store's own task settings (read from a run's ``spec.json``) with the same envs per worker: the
zero action (hold still) and the untrained policy's exploration (Gaussian actions with the learner's
initial standard deviation, ``exp(sigma_init)``). A rung learns when its curve rises clearly above
both. Beside each curve, the share of finished episodes that ended in a drop (a rising return with
a rising drop rate is a policy that learned to drop, not to hold).

    .tactile/venv/bin/python python_worker/benchmarks/ladder.py results/ladder-spin [...] [--markdown]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from tactile.shared import core
from tactile.shared.runfolder import RunPaths
from tactile.sim.controls import control


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or the platform's machine type."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def runs_of(store: Path) -> list[tuple[dict[str, Any], list[dict[str, Any]]]]:
    """``(spec, metrics rows)`` of every run folder with metrics."""
    out = []
    for d in sorted((store / "runs").iterdir()):
        paths = RunPaths(d)
        if paths.spec.is_file() and paths.metrics.is_file():
            rows = [json.loads(line) for line in paths.metrics.read_text().splitlines() if line.strip()]
            out.append((json.loads(paths.spec.read_text()), rows))
    return out


def binned(rows: list[dict[str, Any]], width: int, key: str = "consecutive_successes_mean") -> list[float | None]:
    """The mean of ``key`` (by default the consecutive successes; ``drop_rate`` for the share of
    episodes that ended in a drop) over the episodes finished in each bin of ``width`` epochs."""
    bins: dict[int, list[float]] = defaultdict(list)
    for r in rows:
        n = r.get("episodes_finished") or 0
        if n and r.get(key) is not None:
            bins[(int(r["epoch"]) - 1) // width] += [float(r[key])] * int(n)
    last = (max(int(r["epoch"]) for r in rows) - 1) // width if rows else -1
    return [float(np.mean(bins[b])) if bins[b] else None for b in range(last + 1)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stores", nargs="+", type=Path)
    p.add_argument("--bin", type=int, default=50, help="epochs per bin")
    p.add_argument("--control-steps", type=int, default=1000, help="env steps per environment for each control")
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args()
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}, {time.strftime('%Y-%m-%d')}")
    for store in a.stores:
        runs = runs_of(store)
        if not runs:
            print(f"{store}: no runs with metrics")
            continue
        spec = runs[0][0]
        std = math.exp(float(spec["learner"]["sigma_init"]))
        zero, zero_drops = control(spec, "zero", 0.0, a.control_steps)
        rand, rand_drops = control(spec, "random", std, a.control_steps)
        by_config: dict[str, list[list[float | None]]] = defaultdict(list)
        drops_by_config: dict[str, list[list[float | None]]] = defaultdict(list)
        for s, rows in runs:
            # A plan with [[regime]] tables: one curve per regime and configuration.
            label = f"{s['config']['label']} ({s['regime']})" if s.get("regime") else s["config"]["label"]
            by_config[label].append(binned(rows, a.bin))
            drops_by_config[label].append(binned(rows, a.bin, "drop_rate"))
        b = spec["budget"]
        print(f"\n{store.name}: {len(runs)} runs, {b['num_envs']} envs x horizon {b['horizon']} = {b['num_envs'] * b['horizon']} env steps per epoch; "
              f"controls on the same task: zero action {zero:.2f} (drops {zero_drops:.2f}), exploration (std {std:.2f}) {rand:.2f} (drops {rand_drops:.2f})")
        for label, curves in by_config.items():
            width = max(len(c) for c in curves)
            header = [f"{k * a.bin + 1}-{(k + 1) * a.bin}" for k in range(width)]
            cells = []
            for k in range(width):
                vals = [c[k] for c in curves if k < len(c) and c[k] is not None]
                cells.append(f"{np.mean(vals):.2f} [{min(vals):.2f}, {max(vals):.2f}]" if len(vals) > 1 else (f"{vals[0]:.2f}" if vals else "-"))
            seeds = len(curves)
            drops = [float(np.mean([c[k] for c in drops_by_config[label] if k < len(c) and c[k] is not None] or [float("nan")])) for k in range(width)]
            if a.markdown:
                print(f"\n{label} ({seeds} seed{'s' if seeds > 1 else ''}), consecutive successes per epoch bin (mean [min, max] over seeds):\n")
                print("| epochs | " + " | ".join(header) + " |")
                print("|---|" + "---|" * width)
                print(f"| {label} | " + " | ".join(cells) + " |")
                print("| drop rate | " + " | ".join(f"{d:.2f}" for d in drops) + " |")
            else:
                print(f"  {label} ({seeds} seeds): " + "  ".join(f"{h}: {c}" for h, c in zip(header, cells)))
                print("  drop rate (mean over seeds): " + "  ".join(f"{h}: {d:.2f}" for h, d in zip(header, drops)))
    print(f"\n(consecutive successes = goals reached per finished episode; window {a.bin} epochs; core {core.SMOOTHING_WINDOW}-epoch smoothing is not applied here)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
