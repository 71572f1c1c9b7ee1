"""``python -m tactile gpu-check --out DIR --minutes M``: one bounded check of the GPU half on an
offline node, ending within ``M`` minutes with one JSON object (printed, and kept as
``DIR/gpu-check.json``).

Usage::

    python -m tactile gpu-check --out DIR --minutes M [--device cuda|cpu] [--worlds 1024,4096,8192]
        [--tests DIR] [--benchmarks DIR] [--parts doctor,parity,bench,resume,train]

``--tests`` and ``--benchmarks`` default to ``python_worker/tests`` and ``python_worker/benchmarks``
of the repository this module was installed from when they exist, else ``./tests`` and
``./benchmarks`` of the current folder (where the kit puts them beside the check).

The parts, in order, each one subprocess of ``sys.executable`` (its process group killed when it
runs past its limit):

1. ``doctor``: ``python -m tactile gpu-info`` (torch's CUDA devices, Warp's devices and driver, a Warp
   kernel compiled and run on each device), with ``versions`` (the packages a result depends on) and
   ``packages`` (every installed distribution and its version), so the JSON says what ran. With
   ``--device cuda`` it fails when torch sees no CUDA device or no Warp kernel ran on one.
2. ``parity``: the MuJoCo Warp parity tests, ``pytest <tests>/test_warp.py`` (and
   ``test_env_matrix.py`` when present) with ``TACTILE_WARP_DEVICE=<device>``; figures ``tests``,
   ``passed``, ``failed``, ``errors``, ``skipped`` from pytest's JUnit XML (``DIR/parity-junit.xml``),
   ``failures`` (the failed tests' names) and the ``slowest`` tests. A part that ran out counts the
   progress characters pytest printed instead (``partial: true``). ``--parity-k`` passes ``-k``.
   It fails when a test failed or none passed.
3. ``bench``: ``<benchmarks>/bench_warp.py --device <device> --worlds <worlds>`` (plus
   ``--bench-args``); its JSON as it printed it (docs/benchmarks.md): per world count the env steps per
   second with the 19 region sensors, the physics alone, the task logic alone, and training with the
   study's network, each with its ratio to the CPU backend measured in the same run.
4. ``resume``: the GPU resume tolerance. A tiny run (``resume_spec``) on the warp backend trained
   uninterrupted, and the same spec interrupted (SIGTERM once the worker reports epoch
   ``interrupt_after``, which checkpoints and exits with the interrupted code) and resumed with the
   same ``python -m tactile train --run-dir``. ``max_abs_diff`` is the largest absolute difference of
   any metric of ``metrics.jsonl`` (timings left out) at any epoch between the two, ``worst`` where it
   is, ``per_epoch`` the largest difference at each epoch: 0 on Warp's CPU device (exact resume); on
   a GPU a small number is the device's non-determinism, a large one a resume that lost state.
5. ``train``: the rest of the time. The study's task (``sweeps/ladder/3-study.toml``: every task and
   learner setting at its default, tennis, no touch) on the warp backend at ``--train-envs`` envs
   (4096 on cuda with the study's network, 64 on cpu with the CPU network), horizon 16, with a budget
   of epochs it cannot finish; stopped by SIGTERM when its time runs out (the worker checkpoints and
   exits), keeping the metrics so far. Before it, the negative controls on the same task and envs
   (``controls``, ``tactile.sim.controls.control``, as ``benchmarks/ladder.py`` computes them): the
   zero action and the untrained policy's exploration (Gaussian actions of std ``exp(sigma_init)``),
   each the mean successes per finished episode over ``--control-steps`` steps and the share of those
   episodes that ended in a drop. ``curve`` is the run's consecutive successes per epoch (the running
   average the run's score is computed from), ``successes_per_episode`` the mean over the episodes that
   finished in each epoch (``None`` where none did), the number to set beside the controls; the run
   learns where it rises clearly above both.

Limits: the check's time is ``60 * M`` seconds less ``RESERVE_S`` for the last write. Each part gets
the time left times its share (``SHARES``) over the shares of the parts still to run, so a part that
finishes early leaves its time to the later ones; ``train`` gets all that is left. The environment
variable ``TACTILE_GPU_CHECK_LIMITS`` (``part=seconds,...``, e.g. ``parity=30``) caps chosen parts'
limits.

Output: ``DIR/gpu-check.json`` is rewritten atomically when each part starts and ends, and every
10 s while one runs (with the figures ``resume`` and ``train`` have so far); every part's stdout and
stderr go to ``DIR/gpu-check.log``, each line prefixed with the part's name (``name|`` stdout,
``name!|`` stderr). The JSON (``CheckReport``): ``status`` (``running`` until the end, then ``ok``
when every part is, ``interrupted`` when the check was stopped by SIGINT or SIGTERM, else
``failed``), ``seconds``, ``limit_s``, the settings, ``summary`` (parts per status), and ``parts``:
per part ``status`` (``pending``, ``running``, ``ok``, ``failed``, ``timed_out``, ``interrupted``),
``seconds``, ``limit_s``, ``returncode`` (``None`` when killed), ``command``, ``figures`` (what the
part measured, kept from a part that timed out as far as it got), ``error`` (why a part failed, when
its output does not say) and, unless it is ``ok``, ``tail`` (the end of what it printed). The
command's exit code is 0 when every part is ``ok``, 1 otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import json
import math
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any

from tactile.shared import core
from tactile.shared.runfolder import RunPaths

PARTS = ("doctor", "parity", "bench", "resume", "train")
"""The parts, in the order they run."""
SHARES = {"doctor": 0.08, "parity": 0.22, "bench": 0.15, "resume": 0.25, "train": 0.3}
"""Each part's share of the time left when it starts, over the shares of the parts still to run."""
RESERVE_S = 5.0
"""Seconds kept back for the last write of the JSON."""
LIMITS_ENV = "TACTILE_GPU_CHECK_LIMITS"
"""``part=seconds,...``: caps on chosen parts' limits (a test makes a part run out with it)."""
TAIL_CHARS = 4000
"""How much of a part's output (stdout and stderr) the JSON keeps when the part is not ``ok``."""
TIMING_KEYS = frozenset({"wall_s", "steps_per_s", "env_time_s", "rollout_time_s", "update_time_s", "epoch_time_s"})
"""``metrics.jsonl`` fields that are wall-clock timings (never compared between runs)."""


# -- settings -------------------------------------------------------------------------------------


def _repo_dir(name: str) -> Path | None:
    """``python_worker/<name>`` of the repository this module lies in (an editable install), or
    ``None`` when the module was installed elsewhere (a wheel in the kit's target folder)."""
    worker = Path(__file__).resolve().parents[3]
    d = worker / name
    return d if (worker / "src" / "tactile" / "gpu").is_dir() and (worker / "pyproject.toml").is_file() and d.is_dir() else None


def default_dir(name: str) -> Path:
    """Where ``--tests`` / ``--benchmarks`` point by default: the repository's folder, else ``./name``."""
    return _repo_dir(name) or Path.cwd() / name


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m tactile gpu-check", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, type=Path, help="folder of gpu-check.json, gpu-check.log and the parts' run folders")
    p.add_argument("--minutes", required=True, type=float, help="the whole check's time limit")
    p.add_argument("--device", choices=["cuda", "cpu"], default="cuda", help="Warp device of every part (default cuda)")
    p.add_argument("--worlds", default=None, help="bench_warp.py's world counts (default 1024,4096,8192 on cuda, 16 on cpu)")
    p.add_argument("--tests", type=Path, default=None, help="folder holding test_warp.py (default: the repository's python_worker/tests, else ./tests)")
    p.add_argument("--benchmarks", type=Path, default=None, help="folder holding bench_warp.py (default: the repository's, else ./benchmarks)")
    p.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated parts to run, of {','.join(PARTS)}")
    p.add_argument("--parity-k", default=None, help="pytest -k expression for the parity tests (default: all of them)")
    p.add_argument("--bench-args", default="", help='more arguments for bench_warp.py, e.g. "--steps 2 --train-epochs 2"')
    p.add_argument("--train-envs", type=int, default=None, help="envs of the training run and the controls (default 4096 on cuda, 64 on cpu)")
    p.add_argument("--train-horizon", type=int, default=16)
    p.add_argument("--control-steps", type=int, default=None, help="env steps of each negative control (default 1000 on cuda, 200 on cpu)")
    p.add_argument("--task-json", default="{}", help="task settings over the defaults for resume and train (JSON object)")
    return p


def part_limits_from_env(text: str | None) -> dict[str, float]:
    """``TACTILE_GPU_CHECK_LIMITS`` parsed: ``{"parity": 30.0}`` from ``parity=30``."""
    out: dict[str, float] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        if not sep or name.strip() not in PARTS:
            raise ValueError(f"{LIMITS_ENV}: {item!r} is not part=seconds with a part of {', '.join(PARTS)}")
        out[name.strip()] = float(value)
    return out


def part_limit(name: str, left_s: float, remaining: list[str], caps: dict[str, float]) -> float:
    """The limit of part ``name`` when ``left_s`` seconds are left for it and ``remaining`` (it
    and the parts after it): its share of the time left; the last part gets all of it."""
    share = SHARES[name] / sum(SHARES[p] for p in remaining)
    limit = left_s * share
    return max(0.0, min(limit, caps.get(name, math.inf)))


# -- running one part -----------------------------------------------------------------------------


class PartRun:
    """One subprocess of a part: its output streamed into the log (``name| `` before each line) and
    kept, its process group killed at the limit."""

    def __init__(self, name: str, log: IO[str], lock: threading.Lock) -> None:
        self.name = name
        self.log = log
        self.lock = lock
        self.stdout: list[str] = []
        self.output: list[str] = []

    def _pump(self, stream: IO[str], keep: list[str] | None, tag: str) -> None:
        for line in stream:
            with self.lock:
                self.log.write(f"{self.name}{tag}| {line}" if line.endswith("\n") else f"{self.name}{tag}| {line}\n")
                self.log.flush()
            self.output.append(line)
            if keep is not None:
                keep.append(line)

    def run(
        self, argv: list[str], limit_s: float, env: dict[str, str] | None = None, on_tick: Callable[[], None] | None = None, tick_s: float = 10.0
    ) -> tuple[int | None, bool]:
        """``(returncode, timed_out)``; the return code is ``None`` when the part was killed.
        ``on_tick`` is called every ``tick_s`` seconds while the part runs. An exception here (the
        check itself stopped by a signal) kills the part's process group before it propagates."""
        with self.lock:
            self.log.write(f"{self.name}| $ {shlex.join(argv)}  (limit {limit_s:.0f} s)\n")
            self.log.flush()
        proc = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
            errors="replace",
            env=env,
            start_new_session=True,
        )
        assert proc.stdout is not None and proc.stderr is not None
        pumps = [
            threading.Thread(target=self._pump, args=(proc.stdout, self.stdout, ""), daemon=True),
            threading.Thread(target=self._pump, args=(proc.stderr, None, "!"), daemon=True),
        ]
        for t in pumps:
            t.start()
        timed_out = False
        end = time.monotonic() + limit_s
        try:
            while proc.poll() is None:
                left = end - time.monotonic()
                if left <= 0:
                    timed_out = True
                    with self.lock:
                        self.log.write(f"{self.name}| ran past its limit of {limit_s:.0f} s; killed\n")
                        self.log.flush()
                    kill_group(proc)
                    break
                try:
                    proc.wait(timeout=min(left, tick_s))
                except subprocess.TimeoutExpired:
                    if on_tick is not None:
                        on_tick()
        except BaseException:
            kill_group(proc)
            raise
        for t in pumps:
            t.join(timeout=10)
        return (None if timed_out else proc.returncode), timed_out

    def tail(self) -> str:
        return "".join(self.output)[-TAIL_CHARS:]


def kill_group(proc: subprocess.Popen[str]) -> None:
    """SIGKILL to ``proc``'s process group (the part and every process it started)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def last_json(lines: Iterable[str]) -> dict[str, Any] | None:
    """The last line of ``lines`` that is a JSON object."""
    found: dict[str, Any] | None = None
    for line in lines:
        s = line.strip()
        if s.startswith("{"):
            try:
                v = json.loads(s)
            except ValueError:
                continue
            if isinstance(v, dict):
                found = v
    return found


def read_json(path: Path) -> dict[str, Any] | None:
    """``path``'s JSON object, or ``None`` when it is absent or unreadable."""
    try:
        v = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return v if isinstance(v, dict) else None


def write_json_atomic(path: Path, value: Any) -> None:
    """``path`` replaced by ``value`` as JSON in one step (a reader sees the old or the new file)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(value, indent=2, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)


# -- the parts' figures ---------------------------------------------------------------------------


def packages() -> dict[str, str]:
    """Every installed distribution on this interpreter's path and its version."""
    out: dict[str, str] = {}
    for dist in importlib.metadata.distributions():
        name = dist.metadata["Name"]
        if name and name not in out:
            out[name] = dist.version
    return dict(sorted(out.items(), key=lambda kv: kv[0].lower()))


def doctor_figures(stdout: list[str]) -> dict[str, Any]:
    from tactile.shared.info import versions

    return {"gpu_info": last_json(stdout), "versions": versions(), "packages": packages()}


def junit_figures(path: Path) -> dict[str, Any] | None:
    """Counts of a pytest JUnit XML file, the failed tests' names and the five slowest tests."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return None
    suites = [root] if root.tag == "testsuite" else list(root.iter("testsuite"))
    n = {k: sum(int(s.get(k, "0")) for s in suites) for k in ("tests", "failures", "errors", "skipped")}
    cases = list(root.iter("testcase"))
    failed = [f"{c.get('classname')}::{c.get('name')}" for c in cases if c.find("failure") is not None or c.find("error") is not None]
    slowest = sorted(cases, key=lambda c: -float(c.get("time", "0")))[:5]
    return {
        "tests": n["tests"],
        "passed": n["tests"] - n["failures"] - n["errors"] - n["skipped"],
        "failed": n["failures"],
        "errors": n["errors"],
        "skipped": n["skipped"],
        "seconds": round(sum(float(s.get("time", "0")) for s in suites), 1),
        "failures": failed,
        "slowest": [{"test": f"{c.get('classname')}::{c.get('name')}", "seconds": round(float(c.get("time", "0")), 1)} for c in slowest],
    }


_PROGRESS = re.compile(r"^(?:\S+\.py )?([.FEsxX]+)\s*(?:\[\s*\d+%\])?\s*$")


def progress_figures(stdout: list[str]) -> dict[str, Any]:
    """The counts of pytest's ``-q`` progress characters (a run that was killed wrote no XML)."""
    chars = "".join(m.group(1) for m in (_PROGRESS.match(line.rstrip("\n")) for line in stdout) if m)
    passed = chars.count(".") + chars.count("X")
    failed, errors, skipped = chars.count("F"), chars.count("E"), chars.count("s") + chars.count("x")
    return {"tests": passed + failed + errors + skipped, "passed": passed, "failed": failed, "errors": errors, "skipped": skipped, "partial": True}


def metrics_rows(path: Path) -> list[dict[str, Any]]:
    """The lines of a ``metrics.jsonl`` (a torn last line is left out)."""
    rows = []
    try:
        text = path.read_text(encoding="utf-8")
    except OSError:
        return []
    for line in text.splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            continue
    return rows


def largest_difference(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> dict[str, Any]:
    """The largest absolute difference of any numeric metric (timings left out) at any epoch between
    two runs' ``metrics.jsonl`` rows, where it is, and the largest at each epoch."""
    worst: dict[str, Any] = {"epoch": None, "key": None, "a": None, "b": None}
    best = 0.0
    per_epoch: list[float] = []
    compared = 0
    mismatched: list[str] = []
    for ra, rb in zip(a, b):
        top = 0.0
        for k in sorted(set(ra) | set(rb)):
            if k in TIMING_KEYS:
                continue
            va, vb = ra.get(k), rb.get(k)
            if isinstance(va, bool) or isinstance(vb, bool) or not isinstance(va, (int, float)) or not isinstance(vb, (int, float)):
                if va != vb:
                    mismatched.append(f"{ra.get('epoch')}:{k}")
                continue
            compared += 1
            d = abs(float(va) - float(vb))
            if not math.isfinite(d):
                d = math.inf
            top = max(top, d)
            if d > best or worst["key"] is None:
                best = d
                worst = {"epoch": ra.get("epoch"), "key": k, "a": va, "b": vb}
        per_epoch.append(top)
    return {
        "max_abs_diff": best,
        "identical": best == 0.0 and not mismatched and len(a) == len(b),
        "worst": worst,
        "per_epoch": per_epoch,
        "values_compared": compared,
        "mismatched": mismatched[:20],
        "epochs": [len(a), len(b)],
    }


# -- resume and train: run by the part's own subprocess (``python -m tactile.gpu.check part FILE``) --


def build_spec(request: dict[str, Any]) -> dict[str, Any]:
    """A spec built by the Rust core as the orchestrator builds one (its run id hashes its content)."""
    from tactile import _core

    spec: dict[str, Any] = json.loads(_core.build_spec_json(json.dumps(request)))
    return spec


def spec_request(
    sweep: str, *, regions: list[str], num_envs: int, horizon: int, epochs: int, checkpoint_every: int, seed: int, task: dict[str, Any], learner: dict[str, Any]
) -> dict[str, Any]:
    return {
        "sweep": sweep,
        "regions": regions,
        "tactile_slots": 5,
        "object": {"name": core.DEFAULT_OBJECT},
        "seed": seed,
        "budget": {"epochs": epochs, "num_envs": num_envs, "horizon": horizon, "checkpoint_every": checkpoint_every, "eval_every": 0, "eval_episodes": 0},
        "task": task,
        "learner": learner,
    }


RESUME_CUDA = (1 << 10, 16, 6)
"""Envs, horizon and epochs of the resume part's run on cuda."""
RESUME_CPU = (2, 4, 4)
"""The same on Warp's CPU device."""


def resume_spec(device: str, task: dict[str, Any]) -> tuple[dict[str, Any], int]:
    """The resume part's spec (a tiny network, every epoch checkpointed) and the epoch after which it
    is interrupted."""
    envs, horizon, epochs = RESUME_CUDA if device == "cuda" else RESUME_CPU
    learner = {"dense_units": 64, "lstm_units": 32, "num_minibatches": 2, "seq_length": 4}
    req = spec_request(
        "gpu-check-resume",
        regions=core.resolve_regions(["fingertips"]),
        num_envs=envs,
        horizon=horizon,
        epochs=epochs,
        checkpoint_every=1,
        seed=3,
        task={**task, "physics": "warp", "device": device},
        learner=learner,
    )
    return build_spec(req), epochs // 2


def train_spec(device: str, num_envs: int, horizon: int, task: dict[str, Any]) -> dict[str, Any]:
    """The train part's spec: the study's task at ``num_envs`` envs with an epoch budget it cannot
    finish; the study's network on cuda, the CPU network (the learner's defaults) on cpu."""

    learner = {"dense_units": core.STUDY_DENSE_UNITS, "lstm_units": core.STUDY_LSTM_UNITS} if device == "cuda" else {}
    req = spec_request(
        "gpu-check-train",
        regions=[],
        num_envs=num_envs,
        horizon=horizon,
        epochs=100_000,
        checkpoint_every=50,
        seed=0,
        task={**task, "physics": "warp", "device": device},
        learner=learner,
    )
    return build_spec(req)


def write_spec(run_dir: Path, spec: dict[str, Any]) -> None:
    if run_dir.exists():
        shutil.rmtree(run_dir)  # a folder of an earlier check would be resumed, not trained anew
    run_dir.mkdir(parents=True)
    RunPaths(run_dir).spec.write_text(json.dumps(spec, indent=2), encoding="utf-8")


def train_command(run_dir: Path) -> list[str]:
    return [sys.executable, "-m", "tactile", "train", "--run-dir", str(run_dir)]


def _echo(stream: IO[str], on_line: Callable[[dict[str, Any]], None] | None = None) -> None:
    """Copy a worker's protocol lines to this process's stdout, calling ``on_line`` with each."""
    for line in stream:
        sys.stdout.write(line)
        sys.stdout.flush()
        if on_line is not None:
            try:
                v = json.loads(line)
            except ValueError:
                continue
            if isinstance(v, dict):
                on_line(v)


def train_worker(run_dir: Path, on_line: Callable[[dict[str, Any]], None] | None = None) -> tuple[subprocess.Popen[str], threading.Thread]:
    """A worker training ``run_dir`` (stderr inherited; stdout echoed by a thread)."""
    proc = subprocess.Popen(train_command(run_dir), stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    t = threading.Thread(target=_echo, args=(proc.stdout, on_line), daemon=True)
    t.start()
    return proc, t


def run_resume(req: dict[str, Any], figures_path: Path) -> int:
    """The resume part: an uninterrupted run and an interrupted-then-resumed one of the same spec."""

    out = Path(req["out"]) / "resume"
    task = dict(req["task"])
    spec, cut_after = resume_spec(req["device"], task)
    figures: dict[str, Any] = {
        "run_id": spec["run_id"],
        "budget": spec["budget"],
        "learner": {k: spec["learner"][k] for k in ("dense_units", "lstm_units")},
        "interrupt_after": cut_after,
    }
    full, cut = out / "full", out / "cut"
    write_spec(full, spec)
    write_spec(cut, spec)
    # the uninterrupted run and the one to interrupt side by side (one device, two processes)
    t0 = time.perf_counter()
    signalled = threading.Event()
    procs: list[subprocess.Popen[str]] = []

    def on_line(line: dict[str, Any]) -> None:
        if line.get("event") == "epoch" and int(line.get("epoch", 0)) >= cut_after and not signalled.is_set():
            signalled.set()
            procs[0].send_signal(signal.SIGTERM)

    proc, t = train_worker(cut, on_line)
    procs.append(proc)
    whole, tw = train_worker(full)
    figures["cut_exit"] = proc.wait()
    t.join()
    figures["full_exit"] = whole.wait()
    tw.join()
    figures["side_by_side_s"] = round(time.perf_counter() - t0, 1)
    write_json_atomic(figures_path, figures)
    figures["stopped_at_epoch"] = len(metrics_rows(RunPaths(cut).metrics))
    t0 = time.perf_counter()
    started: list[int] = []
    proc, t = train_worker(cut, lambda ln: started.append(int(ln["resumed_from_epoch"])) if ln.get("event") == "started" else None)
    figures["resumed_exit"] = proc.wait()
    t.join()
    figures["resumed_from_epoch"] = started[0] if started else None
    figures["resumed_s"] = round(time.perf_counter() - t0, 1)
    figures["interrupted_code"] = core.EXIT_INTERRUPTED
    figures.update(largest_difference(metrics_rows(RunPaths(full).metrics), metrics_rows(RunPaths(cut).metrics)))
    write_json_atomic(figures_path, figures)
    ok = (
        figures["full_exit"] == 0
        and figures["cut_exit"] == core.EXIT_INTERRUPTED
        and figures["resumed_exit"] == 0
        and figures["epochs"][0] == figures["epochs"][1] == spec["budget"]["epochs"]
    )
    return 0 if ok else 1


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def curve_figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The training run's learning curve from its ``metrics.jsonl`` rows."""
    import statistics

    sps = [float(r["steps_per_s"]) for r in rows[1:] if isinstance(r.get("steps_per_s"), (int, float))]
    return {
        "epochs": len(rows),
        "env_steps": int(rows[-1]["env_steps"]) if rows else 0,
        "curve": [r.get("consecutive_successes") for r in rows],
        "successes_per_episode": [r.get("consecutive_successes_mean") for r in rows],
        "episodes_finished": [r.get("episodes_finished") for r in rows],
        "drop_rate": [r.get("drop_rate") for r in rows],
        "episode_return": [r.get("episode_return") for r in rows],
        "steps_per_s_median": round(statistics.median(sps), 1) if sps else None,
        "first_epoch_s": round(float(rows[0]["epoch_time_s"]), 1) if rows and isinstance(rows[0].get("epoch_time_s"), (int, float)) else None,
    }


def release_device_memory() -> None:
    """The controls' envs freed, and torch's cached device memory with them (the worker trains in
    another process on the same device)."""
    import gc

    gc.collect()
    import torch

    if torch.cuda.is_available():
        torch.cuda.empty_cache()


def run_train(req: dict[str, Any], figures_path: Path) -> int:
    """The train part: the controls, then the study's task until ``req["stop_after_s"]`` (from the
    part's start), then SIGTERM and up to ``req["grace_s"]`` for the worker to checkpoint and exit."""
    deadline = time.monotonic() + float(req["stop_after_s"])
    run_dir = Path(req["out"]) / "train" / "run"
    spec = train_spec(req["device"], int(req["train_envs"]), int(req["train_horizon"]), dict(req["task"]))
    figures: dict[str, Any] = {
        "run_id": spec["run_id"],
        "num_envs": spec["budget"]["num_envs"],
        "horizon": spec["budget"]["horizon"],
        "learner": {k: spec["learner"][k] for k in ("dense_units", "lstm_units", "sigma_init")},
        "controls": {},
    }
    write_json_atomic(figures_path, figures)
    from tactile.sim.controls import control

    source = "tactile.sim.controls.control"
    steps = int(req["control_steps"])
    std = math.exp(float(spec["learner"]["sigma_init"]))
    figures["controls_from"] = source
    for name, policy, s in (("zero_action", "zero", 0.0), ("exploration", "random", std)):
        t0 = time.perf_counter()
        succ, drop = control(spec, policy, s, steps)
        figures["controls"][name] = {
            "successes_per_episode": _finite(succ),
            "drop_rate": _finite(drop),
            "std": s,
            "steps": steps,
            "seconds": round(time.perf_counter() - t0, 1),
        }
        write_json_atomic(figures_path, figures)
    release_device_memory()

    write_spec(run_dir, spec)
    proc, t = train_worker(run_dir)
    metrics = RunPaths(run_dir).metrics
    stopped = "finished"
    while proc.poll() is None:
        if time.monotonic() >= deadline:
            stopped = "sigterm"
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=float(req["grace_s"]))
            except subprocess.TimeoutExpired:
                stopped = "killed"
                proc.kill()
                proc.wait()
            break
        time.sleep(min(2.0, max(0.05, deadline - time.monotonic())))
        figures.update(curve_figures(metrics_rows(metrics)))
        write_json_atomic(figures_path, figures)
    t.join(timeout=10)
    figures.update(curve_figures(metrics_rows(metrics)))
    figures["stopped"] = stopped
    figures["exit_code"] = proc.returncode
    write_json_atomic(figures_path, figures)
    return 0 if figures["epochs"] > 0 and stopped != "killed" else 1


def main_part(argv: list[str]) -> int:
    """``python -m tactile.gpu.check part REQUEST.json``: run the ``resume`` or ``train`` part."""
    req_path = Path(argv[1])
    req = json.loads(req_path.read_text(encoding="utf-8"))
    figures_path = Path(req["figures"])
    return {"resume": run_resume, "train": run_train}[req["part"]](req, figures_path)


# -- the check ------------------------------------------------------------------------------------


class CheckReport:
    """``DIR/gpu-check.json``: the settings, and each part's status, times and figures, rewritten
    atomically on every change."""

    def __init__(self, path: Path, settings: dict[str, Any], parts: list[str]) -> None:
        self.path = path
        self.t0 = time.monotonic()
        self.data: dict[str, Any] = {
            "check": "gpu-check",
            "status": "running",
            "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "finished": None,
            "seconds": 0.0,
            **settings,
            "parts": {p: {"status": "pending", "seconds": None, "limit_s": None, "returncode": None, "command": None, "figures": None} for p in parts},
        }
        self.write()

    def part(self, name: str) -> dict[str, Any]:
        p: dict[str, Any] = self.data["parts"][name]
        return p

    def write(self) -> None:
        self.data["seconds"] = round(time.monotonic() - self.t0, 1)
        write_json_atomic(self.path, self.data)

    def finish(self, interrupted: bool = False) -> dict[str, Any]:
        statuses = [p["status"] for p in self.data["parts"].values()]
        self.data["status"] = "interrupted" if interrupted else ("ok" if all(s == "ok" for s in statuses) else "failed")
        self.data["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        self.data["summary"] = {s: statuses.count(s) for s in sorted(set(statuses))}
        self.write()
        return self.data


def part_command(name: str, a: argparse.Namespace, out: Path, limit_s: float) -> tuple[list[str], dict[str, str], str | None]:
    """The argv and environment of part ``name``, and why it cannot run (a missing file) or ``None``."""
    py = sys.executable
    env = dict(os.environ)
    if name == "doctor":
        return [py, "-m", "tactile", "gpu-info"], env, None
    if name == "parity":
        files = [a.tests / f for f in ("test_warp.py", "test_env_matrix.py") if (a.tests / f).is_file()]
        if not (a.tests / "test_warp.py").is_file():
            return [], env, f"{a.tests / 'test_warp.py'} is missing (pass --tests DIR)"
        env["TACTILE_WARP_DEVICE"] = a.device
        argv = [py, "-m", "pytest", *map(str, files), "-q", "-p", "no:cacheprovider", f"--junitxml={out / 'parity-junit.xml'}"]
        return argv + (["-k", a.parity_k] if a.parity_k else []), env, None
    if name == "bench":
        script = a.benchmarks / "bench_warp.py"
        if not script.is_file():
            return [], env, f"{script} is missing (pass --benchmarks DIR)"
        return [py, str(script), "--device", a.device, "--worlds", a.worlds, *shlex.split(a.bench_args)], env, None
    # resume and train: this module in their own process, told what to do by a request file
    grace = min(60.0, max(5.0, 0.1 * limit_s))
    req = {
        "part": name,
        "out": str(out),
        "figures": str(out / "parts" / f"{name}.json"),
        "device": a.device,
        "benchmarks": str(a.benchmarks),
        "task": json.loads(a.task_json),
        "train_envs": a.train_envs,
        "train_horizon": a.train_horizon,
        "control_steps": a.control_steps,
        "stop_after_s": max(1.0, limit_s - 2 * grace),
        "grace_s": grace,
    }
    req_path = out / "parts" / f"{name}.request.json"
    write_json_atomic(req_path, req)
    (out / "parts" / f"{name}.json").unlink(missing_ok=True)
    return [py, "-m", "tactile.gpu.check", "part", str(req_path)], env, None


def part_figures(name: str, out: Path, stdout: list[str]) -> dict[str, Any] | None:
    if name == "doctor":
        return doctor_figures(stdout)
    if name == "parity":
        return junit_figures(out / "parity-junit.xml") or progress_figures(stdout)
    if name == "bench":
        return last_json(stdout)
    return read_json(out / "parts" / f"{name}.json")


def figures_problem(name: str, figures: dict[str, Any], device: str) -> str | None:
    """Why a part that exited 0 still failed: on cuda, a doctor that found no GPU for torch or no
    Warp kernel that ran on a CUDA device; parity tests that did not run."""
    if name == "doctor" and device == "cuda":
        info = figures.get("gpu_info") or {}
        if not (info.get("torch") or {}).get("cuda_available"):
            return "torch sees no CUDA device"
        kernels = (info.get("warp") or {}).get("kernels") or {}
        if not any(k.startswith("cuda") and str(v).startswith("ok") for k, v in kernels.items()):
            return f"no Warp kernel ran on a CUDA device: {kernels}"
    if name == "parity" and figures.get("passed", 0) == 0:
        return "no parity test passed"
    return None


def run_parts(a: argparse.Namespace, parts: list[str], out: Path, report: CheckReport, deadline: float, caps: dict[str, float]) -> None:
    """Each of ``parts`` in its own subprocess under its limit, the report written as they go."""
    lock = threading.Lock()
    with open(out / "gpu-check.log", "w", encoding="utf-8") as log:
        for i, name in enumerate(parts):
            limit = part_limit(name, deadline - time.monotonic(), parts[i:], caps)
            entry = report.part(name)
            entry["limit_s"] = round(limit, 1)
            argv_p, env, missing = part_command(name, a, out, limit)
            entry["command"] = argv_p or None
            if missing is not None:
                entry.update(status="failed", seconds=0.0, error=missing)
                report.write()
                continue
            entry["status"] = "running"
            report.write()
            run = PartRun(name, log, lock)
            t0 = time.monotonic()

            def tick(name: str = name, entry: dict[str, Any] = entry, run: PartRun = run, t0: float = t0) -> None:
                if name in ("resume", "train"):  # their figures as they come
                    entry["figures"] = part_figures(name, out, run.stdout)
                entry["seconds"] = round(time.monotonic() - t0, 1)
                report.write()

            try:
                code, timed_out = run.run(argv_p, limit, env, on_tick=tick)
            except OSError as e:  # the interpreter could not be started
                code, timed_out = None, False
                entry["error"] = str(e)
            except (KeyboardInterrupt, SystemExit):  # the check stopped by SIGINT or SIGTERM: the part is killed, the JSON written
                entry.update(status="interrupted", seconds=round(time.monotonic() - t0, 1), figures=part_figures(name, out, run.stdout), tail=run.tail())
                raise
            entry["seconds"] = round(time.monotonic() - t0, 1)
            entry["returncode"] = code
            entry["figures"] = part_figures(name, out, run.stdout)
            problem = None if timed_out or code != 0 or not entry["figures"] else figures_problem(name, entry["figures"], a.device)
            if problem is not None:
                entry["error"] = problem
            entry["status"] = "timed_out" if timed_out else ("ok" if code == 0 and entry["figures"] and problem is None else "failed")
            if entry["status"] != "ok":
                entry["tail"] = run.tail()
            report.write()


def _exit_on_sigterm(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """``python -m tactile gpu-check``."""
    argv = sys.argv[1:] if argv is None else argv
    a = _parser().parse_args(argv)
    deadline = time.monotonic() + 60.0 * a.minutes - RESERVE_S
    parts = [p.strip() for p in a.parts.split(",") if p.strip()]
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        raise SystemExit(f"gpu-check: unknown part(s) {', '.join(unknown)}; the parts are {', '.join(PARTS)}")
    parts = [p for p in PARTS if p in parts]
    caps = part_limits_from_env(os.environ.get(LIMITS_ENV))
    a.tests = (a.tests or default_dir("tests")).resolve()
    a.benchmarks = (a.benchmarks or default_dir("benchmarks")).resolve()
    a.worlds = a.worlds or ("1024,4096,8192" if a.device == "cuda" else "16")
    a.train_envs = a.train_envs or (4096 if a.device == "cuda" else 64)
    a.control_steps = a.control_steps or (1000 if a.device == "cuda" else 200)
    json.loads(a.task_json)  # a bad --task-json fails here, not in a part
    out: Path = a.out.resolve()
    (out / "parts").mkdir(parents=True, exist_ok=True)
    settings = {
        "minutes": a.minutes,
        "limit_s": round(60.0 * a.minutes, 1),
        "device": a.device,
        "worlds": [int(w) for w in a.worlds.split(",")],
        "train_envs": a.train_envs,
        "control_steps": a.control_steps,
        "tests": str(a.tests),
        "benchmarks": str(a.benchmarks),
        "python": sys.version.split()[0],
        "executable": sys.executable,
        "argv": argv,
        "limit_caps": caps,
    }
    report = CheckReport(out / "gpu-check.json", settings, parts)
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        run_parts(a, parts, out, report, deadline, caps)
    except (KeyboardInterrupt, SystemExit):
        print(json.dumps(report.finish(interrupted=True)))
        raise
    data = report.finish()
    print(json.dumps(data))
    return 0 if data["status"] == "ok" else 1


if __name__ == "__main__":
    if sys.argv[1:2] == ["part"]:
        sys.exit(main_part(sys.argv[1:]))
    sys.exit(main())
