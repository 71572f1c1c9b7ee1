"""A run's recorded contact forces painted on the MuJoCo hand, and the ``paint-hand`` command.

``python -m tactile paint-hand --jobs FILE.json`` renders a list of jobs (what ``tactile report``
writes): ``{"values": {"FFdis": 0.4, ...}, "out": "hand.png", "object": "tennis", "size": [w, h]}``
paints values (``tactile.sim.handpaint``); ``{"run": RUN_DIR, "out": "forces.png", "size": ...}``
paints the run's mean contact force per region over its recorded episodes
(``RUN_DIR/episodes/*.mcap``), scaled so that the largest is 1, and names the episodes it averaged
in the ``.json`` beside the PNG. ``--values JSON --out FILE.png`` renders one set of values,
``--run RUN_DIR --out FILE.png`` one run's forces.

The command lives here, above ``tactile.sim``, because the forces come from recorded episodes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tactile.episodes.reader import read_episode
from tactile.shared import core
from tactile.shared.runfolder import RunPaths
from tactile.sim import handpaint


def mean_forces(run_dir: str | Path) -> tuple[dict[str, float | None], int, list[str]]:
    """Mean contact-force magnitude (N) per region over every step of a run's recorded episodes
    (``None`` for regions the configuration does not sense), the steps averaged, and the episode
    files' names."""
    files = sorted(RunPaths(Path(run_dir)).episodes.glob("*" + core.EPISODE_SUFFIX))
    if not files:
        raise ValueError(f"{run_dir}: no recorded episodes (no *{core.EPISODE_SUFFIX} file in its episodes folder)")
    total: dict[str, float] = {}
    active: dict[str, bool] = {}
    steps = 0
    for f in files:
        for st in read_episode(f).steps:
            steps += 1
            for name, a, m in zip(st["region_names"], st["active"], st["force_magnitude"], strict=True):
                total[name] = total.get(name, 0.0) + float(m)
                active[name] = active.get(name, False) or bool(a)
    if steps == 0:
        raise ValueError(f"{run_dir}: the recorded episodes have no steps")
    forces = {n: (total.get(n, 0.0) / steps if active.get(n) else None) for n in core.region_names()}
    return forces, steps, [f.name for f in files]


def force_job(run_dir: str, out: str) -> dict[str, Any]:
    """The job that paints a run's mean forces, scaled so that the largest is 1."""
    forces, steps, episodes = mean_forces(run_dir)
    spec_path = RunPaths(Path(run_dir)).spec
    if not spec_path.exists():
        raise ValueError(f"{spec_path}: missing; a run folder made by `tactile run` has one")
    spec = json.loads(spec_path.read_text(encoding="utf-8"))
    top = max((v for v in forces.values() if v is not None), default=0.0)
    values = {n: (v / top if top > 0 else 0.0) if v is not None else None for n, v in forces.items()}
    return {
        "values": values,
        "out": out,
        "object": spec["object"]["name"],
        "scale": "mean contact force (N) over the recorded episodes",
        "range": [0.0, top],
        "steps": steps,
        "episodes": episodes,
        "forces": forces,
    }


def run_jobs(jobs: list[dict[str, Any]]) -> None:
    """Render every job: values as they are, a run's forces through :func:`force_job`."""
    painted = []
    for job in jobs:
        if "run" in job:
            forces = force_job(str(job["run"]), str(job["out"]))
            job = {k: v for k, v in forces.items() if k != "forces"} | {k: v for k, v in job.items() if k == "size"}
        painted.append(job)
    handpaint.run_jobs(painted)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tactile paint-hand", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", help="JSON file with a list of jobs")
    p.add_argument("--values", help="JSON object region -> value in [0, 1] (or null)")
    p.add_argument("--run", help="a run folder: paint its mean contact forces")
    p.add_argument("--out", help="PNG to write (with --values or --run)")
    p.add_argument("--object", default=core.DEFAULT_OBJECT)
    args = p.parse_args(argv)
    try:
        if args.jobs:
            with open(args.jobs, encoding="utf-8") as f:
                run_jobs(json.load(f))
        elif args.values and args.out:
            run_jobs([{"values": json.loads(args.values), "out": args.out, "object": args.object}])
        elif args.run and args.out:
            job = force_job(args.run, args.out)
            handpaint.run_jobs([{k: v for k, v in job.items() if k != "forces"}])
            print(json.dumps({"out": args.out, "steps": job["steps"], "episodes": job["episodes"], "mean_force_n": job["forces"]}))
        else:
            p.error("give --jobs FILE, --values JSON --out FILE.png or --run RUN_DIR --out FILE.png")
    except (ValueError, KeyError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return core.EXIT_BAD_INPUT
    except RuntimeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0
