"""A run's recorded contact forces painted on the MuJoCo hand, and the ``paint-hand`` command.

``python -m tactile paint-hand --jobs FILE.json`` renders a list of jobs (what ``tactile report``
writes): ``{"values": {"FFdis": 0.4, ...}, "out": "hand.png", "object": "tennis", "size": [w, h]}``
paints values (``tactile.sim.handpaint``); ``{"run": RUN_DIR, "out": "forces.png", "size": ...}``
paints the run's mean contact force per region over its recorded episodes
(``RUN_DIR/episodes/*.mcap``), scaled so that the largest is 1, and names the episodes it averaged
in the ``.json`` beside the PNG; with ``"reading": "sensed"`` it paints instead the mean reading as
the policy sensed it (``region_sensed``: after the sensing model's delay, noise, saturation and
quantisation; ``tactile.episodes.messages.sensed_scalar``), which under ``binary`` is the fraction
of steps in contact. ``--values JSON --out FILE.png`` renders one set of values,
``--run RUN_DIR --out FILE.png [--reading sensed|force]`` one run's forces (the default) or
sensed readings.

The command lives here, above ``tactile.sim``, because the forces come from recorded episodes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tactile.episodes.messages import sensed_label, sensed_scalar
from tactile.episodes.reader import read_episode
from tactile.shared import core
from tactile.shared.runfolder import RunPaths
from tactile.sim import handpaint

READINGS = ("force", "sensed")
"""What ``--reading`` paints: the clean contact force, or the reading as the policy sensed it."""


def mean_forces(run_dir: str | Path) -> tuple[dict[str, float | None], int, list[str]]:
    """Mean contact-force magnitude (N) per region over every step of a run's recorded episodes
    (``None`` for regions the configuration does not sense), the steps averaged, and the episode
    files' names."""
    forces, steps, names, _ = mean_readings(run_dir, "force")
    return forces, steps, names


def mean_readings(run_dir: str | Path, reading: str = "force") -> tuple[dict[str, float | None], int, list[str], str | None]:
    """Mean ``reading`` per region over every step of a run's recorded episodes (``None`` for
    regions the configuration does not sense), the steps averaged, the episode files' names and
    the encoding of the sensed readings. ``force``: the clean contact force's magnitude (N);
    ``sensed``: ``sensed_scalar`` of the readings the policy observed (slot 0 under ``normal``,
    ``magnitude`` and ``binary``, where a binary mean is the fraction of steps in contact; |F| of
    slots 0:3 under ``wrench6`` and ``force3``), which needs episodes that recorded them."""
    if reading not in READINGS:
        raise ValueError(f"reading `{reading}` is not one of {', '.join(READINGS)}")
    files = sorted(RunPaths(Path(run_dir)).episodes.glob("*" + core.EPISODE_SUFFIX))
    if not files:
        raise ValueError(f"{run_dir}: no recorded episodes (no *{core.EPISODE_SUFFIX} file in its episodes folder)")
    total: dict[str, float] = {}
    active: dict[str, bool] = {}
    steps = 0
    encodings: set[str | None] = set()
    for f in files:
        ep = read_episode(f)
        if reading == "sensed" and ep.steps:
            if any(st["region_sensed"] is None for st in ep.steps):
                raise ValueError(
                    f"{f}: the episode has no sensed readings (recorded before they were, or by a recorder "
                    "given none); record it again (`python -m tactile evaluate --run-dir RUN_DIR --episodes 1 --record`) "
                    "or paint the clean force (`--reading force`)"
                )
            encodings.add(ep.tactile_encoding)
        for st in ep.steps:
            steps += 1
            values = st["force_magnitude"] if reading == "force" else sensed_scalar(st["region_sensed"])
            for name, a, m in zip(st["region_names"], st["active"], values, strict=True):
                total[name] = total.get(name, 0.0) + float(m)
                active[name] = active.get(name, False) or bool(a)
    if steps == 0:
        raise ValueError(f"{run_dir}: the recorded episodes have no steps")
    if len(encodings) > 1:
        names = ", ".join(sorted(str(e) for e in encodings))
        raise ValueError(f"{run_dir}: the episodes were recorded under different encodings ({names}); their readings do not average")
    means = {n: (total.get(n, 0.0) / steps if active.get(n) else None) for n in core.region_names()}
    return means, steps, [f.name for f in files], next(iter(encodings), None)


def reading_scale(reading: str, encoding: str | None) -> str:
    """The colour bar's caption of a run's painted ``reading`` (``tactile report`` shows it)."""
    if reading == "force":
        return "mean contact force (N) over the recorded episodes"
    if encoding == "binary":
        return "fraction of steps in contact (binary sensor, as the policy sensed it) over the recorded episodes"
    label, unit = sensed_label(encoding)
    return f"mean {label} ({encoding or 'encoding not recorded'} sensor, {unit}; after noise, saturation, quantisation and delay) over the recorded episodes"


def force_job(run_dir: str, out: str, reading: str = "force") -> dict[str, Any]:
    """The job that paints a run's mean forces (or, ``reading="sensed"``, its mean sensed
    readings), scaled so that the largest is 1."""
    forces, steps, episodes, encoding = mean_readings(run_dir, reading)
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
        "scale": reading_scale(reading, encoding),
        "range": [0.0, top],
        "steps": steps,
        "episodes": episodes,
        "forces": forces,
        **({"reading": reading, "tactile_encoding": encoding} if reading == "sensed" else {}),
    }


def run_jobs(jobs: list[dict[str, Any]]) -> None:
    """Render every job: values as they are, a run's forces (or its ``"reading": "sensed"``) through
    :func:`force_job`."""
    painted = []
    for job in jobs:
        if "run" in job:
            forces = force_job(str(job["run"]), str(job["out"]), str(job.get("reading", "force")))
            job = {k: v for k, v in forces.items() if k != "forces"} | {k: v for k, v in job.items() if k == "size"}
        painted.append(job)
    handpaint.run_jobs(painted)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tactile paint-hand", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", help="JSON file with a list of jobs")
    p.add_argument("--values", help="JSON object region -> value in [0, 1] (or null)")
    p.add_argument("--run", help="a run folder: paint its mean contact forces (or --reading sensed)")
    p.add_argument(
        "--reading",
        choices=READINGS,
        default="force",
        help="with --run: the clean contact force (default) or the reading as the policy sensed it (after noise, saturation, quantisation and delay)",
    )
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
            job = force_job(args.run, args.out, args.reading)
            handpaint.run_jobs([{k: v for k, v in job.items() if k != "forces"}])
            if args.reading == "force":
                means = {"mean_force_n": job["forces"]}
            else:
                means = {"mean_sensed": job["forces"], "tactile_encoding": job["tactile_encoding"], "scale": job["scale"]}
            print(json.dumps({"out": args.out, "steps": job["steps"], "episodes": job["episodes"], **means}))
        else:
            p.error("give --jobs FILE, --values JSON --out FILE.png or --run RUN_DIR --out FILE.png")
    except (ValueError, KeyError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return core.EXIT_BAD_INPUT
    except RuntimeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0
