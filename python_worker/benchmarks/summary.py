"""The README's "Benchmarks" section from the output of ``tactile bench all --json``.

    tactile bench all --json > bench.json
    python3 python_worker/benchmarks/summary.py bench.json   # Markdown on stdout

Standard library only: it runs with any Python 3.11.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def spread(x: dict[str, float], digits: int) -> str:
    """``median [min, max]``."""
    return f"{x['median']:.{digits}f} [{x['min']:.{digits}f}, {x['max']:.{digits}f}]"


def section(b: dict[str, Any]) -> str:
    """The Markdown section for one ``tactile bench all --json`` object."""
    m, e, t, w = b["machine"], b["env"], b["train"], b["sweep"]
    v, cd, st, sc = e["steps_per_s_per_core"], t["cpu_default"], t["study"], w["scaling"]
    load = " / ".join(f"{x:.2f}" for x in m["load_start"])
    load_end = " / ".join(f"{x:.2f}" for x in m["load_end"])
    busy = ", while other jobs ran" if m["busy"] else ""
    lines = [
        "## Benchmarks",
        "",
        "`tactile bench env|train|sweep|all [--json]` measures, in one invocation, the figures to plan with; what",
        "each one is and every `--json` key are in [docs/benchmarks.md](docs/benchmarks.md). Measured with",
        f"`tactile bench all --json` (release build) on {b['date'][:10]}: {m['cpu']}, {m['cores']} cores, {m['os']}, MuJoCo",
        f"{m['versions'].get('mujoco', '?')}, torch {m['versions'].get('torch', '?')}{busy}: load average {load} (1, 5, 15 min) at",
        f"the start, {load_end} at the end, so absolute figures are low and noisy; ratios come from one invocation.",
        "Figures are medians over repeats, with [min, max].",
        "",
        f"- **Env** ({e['num_envs']} envs, all 19 regions, default task): {v['ours']['median']:.0f} env steps/s per core;",
        f"  the same models stepped alone with the same controls and {e['substeps']} substeps: {v['raw']['median']:.0f}.",
        f"  ours / raw = **{spread(e['ratio_to_raw'], 2)}**; Gymnasium-Robotics' egg / its physics = {spread(e['gym_ratio_to_raw'], 2)}.",
        f"  Memory: **{e['memory']['bytes_per_env'] / 1e6:.1f} MB** resident per added env at {e['memory']['at_envs']} envs.",
        f"- **Training** ({t['num_envs']} envs x {t['horizon']} steps, one thread): the CPU default network (dense {cd['dense_units']},",
        f"  LSTM {cd['lstm_units']}) trains at **{cd['train_steps_per_s']:.0f} steps/s** ({cd['ratio_to_env_only']:.2f} of env-only, learner share",
        f"  {cd['learner_share'] * 100:.0f} %), the study's (dense {st['dense_units']}, LSTM {st['lstm_units']}) at **{st['train_steps_per_s']:.0f} steps/s**",
        f"  ({st['ratio_to_env_only']:.2f}, learner share {st['learner_share'] * 100:.0f} %).",
        f"- **Orchestrator**: **{w['cpu_per_run_ms']:.1f} ms** of CPU per run over {w['short_runs']} short runs; worker hand-offs",
        f"  {w['handoff_ms']['mean']:.1f} ms on average (max {w['handoff_ms']['max']:.0f} ms); it sleeps while workers run",
        f"  ({w['cpu_ms_per_s_waiting'] * 1000:.0f} µs of CPU per second of waiting), so a quickstart run ({w['long_run_epochs']} epochs,",
        f"  {w['quickstart_run_minutes']:.0f} minutes) costs it about **{w['quickstart_cpu_per_run_s']:.3f} s** of CPU (goal under 0.1 s).",
    ]
    if sc:
        lines += [
            f"  {sc['runs']} real tiny training runs took {sc['wall_s_one_worker']:.1f} s on one worker and {sc['wall_s_all_workers']:.1f} s on",
            f"  {w['jobs']}: {sc['speedup']:.2f}x = {sc['speedup_per_core']:.2f} x cores" + (" (other jobs held the cores)." if m["busy"] else "."),
        ]
    lines += [
        "- **GPU (MuJoCo Warp)**: `tactile bench warp` measures the warp backend against the CPU backend;",
        "  it has not been run on a GPU, and on Warp's CPU device it shows only that the backend works",
        "  (docs/gpu.md).",
        "",
    ]
    return "\n".join(lines)


def main() -> int:
    text = Path(sys.argv[1]).read_text() if len(sys.argv) > 1 else sys.stdin.read()
    sys.stdout.write(section(json.loads(text)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
