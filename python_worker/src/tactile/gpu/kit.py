"""An offline kit for a GPU node: every wheel the worker's GPU path needs for the node's Python,
less what the node already has, split into parts that fit its transfers, with a manifest of
SHA-256s and an installer that needs neither network nor a Rust toolchain.

``tactile gpu kit`` builds the native module's wheel (``tactile``, an abi3 wheel: one build serves
every CPython from 3.11) and runs ``python -m tactile gpu-kit`` in the worker environment, which:

1. reads the pins (``python_worker/requirements.txt``) and the node's ``pip freeze`` (``--have``);
2. walks the worker's runtime dependencies from its roots (:data:`ROOTS`) through the installed
   packages' metadata, stopping at every package the node has (its own dependencies come with
   it: a node with torch brings torch's CUDA libraries), so the kit holds exactly the pins the
   node lacks; a pin the node has at another version is listed in ``runs_with`` (the node runs
   with its version, not the pin);
3. downloads each as a binary wheel for ``--python`` on manylinux x86_64 (``pip download
   --only-binary :all: --no-deps``; a pin with no wheel is built into one, which works for pure
   Python packages only and says so otherwise);
4. adds the tests and benchmarks ``gpu-check`` runs (:data:`CHECK_FILES`), writes
   ``manifest.json`` and ``SHA256SUMS``, and splits every file larger than ``--part-mib`` into
   parts;
5. writes ``install.sh``: ``bash install.sh TARGET`` joins the parts, verifies every hash, checks
   the Python version and installs the wheels with ``pip install --no-index --no-deps --target``.

Then on the node: ``PYTHONPATH=TARGET python3 -m tactile gpu-check --out DIR --minutes 10``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from tactile.shared import core
from tactile.shared.fsio import atomic_write_bytes

ROOTS = (
    "mujoco",
    "mujoco-warp",
    "warp-lang",
    "gymnasium",
    "gymnasium-robotics",
    "rl-games",
    "torch",
    "numpy",
    "mcap",
    "mcap-protobuf-support",
    "foxglove-schemas-protobuf",
    "protobuf",
    "tensorboard",
    "tensorboardx",
    "psutil",
    "pytest",
)
"""What the worker's GPU path imports (training, the warp backend, recording, the check's tests).
Not in the kit unless reached from these: the viewer (rerun-sdk), the linters and maturin."""

CHECK_FILES = (
    "tests/conftest.py",
    "tests/dummy_env.py",
    "tests/test_warp.py",
    "tests/test_env_matrix.py",
    "benchmarks/common.py",
    "benchmarks/bench_warp.py",
    "benchmarks/bench_train.py",
)
"""Files of ``python_worker/`` that ``gpu-check`` runs on the node, copied into the kit as they are."""

PLATFORMS = ("manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64", "linux_x86_64")
"""The wheel platforms a Linux x86_64 node with a recent glibc accepts, most specific first."""


def canonical(name: str) -> str:
    """A distribution name as pip compares them (PEP 503)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def read_pins(text: str, source: str) -> dict[str, str]:
    """``name==version`` lines (comments, blank lines and options skipped), by canonical name."""
    pins: dict[str, str] = {}
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line or line.startswith("-"):
            continue
        m = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)(?:\[[^\]]*\])?\s*==\s*([^\s;]+)(?:\s*;.*)?", line)
        if m:
            pins[canonical(m.group(1))] = m.group(2)
        elif " @ " in line:
            # `name @ file:///...` (a local or editable install in a freeze): the node has it.
            pins[canonical(line.split(" @ ", 1)[0].strip())] = "(local)"
        else:
            raise ValueError(f"{source}:{number}: `{raw.strip()}` is not `name==version`")
    return pins


def requires(name: str) -> list[str]:
    """The canonical names ``name`` requires at run time (extras and markers that do not apply to
    this interpreter left out), from the installed package's metadata."""
    try:
        reqs = metadata.requires(name) or []
    except metadata.PackageNotFoundError:
        return []
    out = []
    for r in reqs:
        spec, _, marker = r.partition(";")
        if "extra ==" in marker or "extra==" in marker:
            continue
        m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", spec)
        if m:
            out.append(canonical(m.group(1)))
    return out


@dataclass
class Selection:
    """What goes into the kit and what the node brings."""

    kit: dict[str, str]
    """Pins to ship, by canonical name."""
    node: dict[str, str]
    """Reached packages the node has, with its version."""
    runs_with: list[dict[str, str]]
    """Pins the node has at another version: ``{"name", "pinned", "node"}``."""


def select(pins: dict[str, str], have: dict[str, str], roots: tuple[str, ...] = ROOTS) -> Selection:
    """Walk the runtime dependencies from ``roots`` over the pins, stopping at what ``have`` has."""
    kit: dict[str, str] = {}
    node: dict[str, str] = {}
    todo = [canonical(r) for r in roots]
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        if name in have:
            node[name] = have[name]
            continue
        if name not in pins:
            continue  # not pinned: an optional dependency the environment leaves out (e.g. triton)
        kit[name] = pins[name]
        todo.extend(requires(name))
    runs_with = [{"name": n, "pinned": pins[n], "node": v} for n, v in sorted(node.items()) if n in pins and pins[n] != v]
    return Selection(dict(sorted(kit.items())), dict(sorted(node.items())), runs_with)


def python_tags(version: str) -> tuple[str, str]:
    """``("3.12", "cp312")`` for ``3.12``."""
    m = re.fullmatch(r"3\.(\d+)", version)
    if not m:
        raise ValueError(f"--python {version}: give a CPython version as MAJOR.MINOR, e.g. 3.12")
    return version, f"cp3{m.group(1)}"


def download(pip: list[str], name: str, version: str, python: str, into: Path) -> Path:
    """The wheel of ``name==version`` for ``python`` on Linux x86_64, downloaded into ``into``;
    built from its source when PyPI has no wheel (pure Python packages only)."""
    ver, tag = python_tags(python)
    before = set(into.iterdir())
    cmd = [*pip, "download", "--quiet", "--no-deps", "--only-binary", ":all:", "--python-version", ver, "--implementation", "cp"]
    cmd += ["--abi", tag, "--abi", "abi3", "--abi", "none"]
    for p in PLATFORMS:
        cmd += ["--platform", p]
    out = subprocess.run([*cmd, "--dest", str(into), f"{name}=={version}"], capture_output=True, text=True)
    if out.returncode != 0:
        # No binary wheel: build one (a pure-Python wheel works on every Python 3).
        out = subprocess.run([*pip, "wheel", "--quiet", "--no-deps", "--wheel-dir", str(into), f"{name}=={version}"], capture_output=True, text=True)
        if out.returncode != 0:
            raise RuntimeError(f"{name}=={version}: no wheel for Python {python} on Linux x86_64, and none could be built: {out.stderr.strip()[-800:]}")
    new = sorted(set(into.iterdir()) - before)
    if len(new) != 1 or new[0].suffix != ".whl":
        raise RuntimeError(f"{name}=={version}: expected one wheel, got {[p.name for p in new]}")
    if not wheel_fits(new[0].name, tag):
        new[0].unlink()
        raise RuntimeError(f"{name}=={version}: the wheel found is not for CPython {python}: {new[0].name}")
    return new[0]


def wheel_fits(filename: str, tag: str) -> bool:
    """Whether a wheel's Python and ABI tags (``name-version[-build]-python-abi-platform.whl``)
    let CPython ``tag`` (``cp312``) load it: its own ABI, the stable ABI, or no ABI from Python 3."""
    python, abi = filename[: -len(".whl")].split("-")[-3:-1]
    return abi == tag or abi == "abi3" or (abi == "none" and any(p in ("py3", tag) for p in python.split(".")))


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def split(path: Path, part_bytes: int) -> list[Path]:
    """``path`` cut into ``path.partNNN`` files of at most ``part_bytes`` (the original removed)."""
    parts = []
    with path.open("rb") as f:
        for i, block in enumerate(iter(lambda: f.read(part_bytes), b"")):
            part = path.with_name(f"{path.name}.part{i:03d}")
            part.write_bytes(block)
            parts.append(part)
    path.unlink()
    return parts


INSTALL_SH = r"""#!/usr/bin/env bash
# Install this kit into TARGET with no network: join the parts, verify every SHA-256, check the
# Python version, install every wheel with pip --no-index --no-deps --target. Then:
#   PYTHONPATH=TARGET python3 -m tactile gpu-check --out DIR --minutes 10
# (run from this folder, so the check finds tests/ and benchmarks/). PYTHON picks the interpreter.
set -euo pipefail
if [ $# -ne 1 ]; then echo "usage: bash install.sh TARGET" >&2; exit 2; fi
kit="$(cd "$(dirname "$0")" && pwd)"
target="$1"
py="${PYTHON:-python3}"
want="@PYTHON@"
have="$("$py" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
if [ "$have" != "$want" ]; then
  echo "install.sh: this kit is for Python $want, but $py is Python $have; build it with tactile gpu kit --python $have (or set PYTHON)" >&2
  exit 2
fi
cd "$kit"
@JOIN@
if ! sha256sum --quiet -c SHA256SUMS; then
  echo "install.sh: a file of the kit is damaged or missing (SHA256SUMS); copy it again" >&2
  exit 1
fi
mkdir -p "$target"
"$py" -m pip install --quiet --disable-pip-version-check --root-user-action=ignore --no-index --no-deps --target "$target" wheels/*.whl
echo "installed $(ls wheels/*.whl | wc -l) wheels into $target; run: PYTHONPATH=$target $py -m tactile gpu-check --out DIR --minutes 10"
"""


def build(args: argparse.Namespace) -> dict[str, Any]:
    """Build the kit in ``args.out``; returns its manifest."""
    out: Path = args.out
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"{out}: not empty; give a new folder to --out")
    python_tags(args.python)
    pins = read_pins(args.requirements.read_text(encoding="utf-8"), str(args.requirements))
    have = read_pins(args.have.read_text(encoding="utf-8"), str(args.have)) if args.have else {}
    chosen = select(pins, have)
    wheels = out / "wheels"
    wheels.mkdir(parents=True)
    pip = [args.pip, "-m", "pip"]
    for name, version in chosen.kit.items():
        print(f"gpu kit: {name}=={version}", file=sys.stderr, flush=True)
        download(pip, name, version, args.python, wheels)
    for w in args.wheel:
        shutil.copy2(w, wheels / Path(w).name)
    for rel in CHECK_FILES:
        src = args.worker / rel
        if not src.exists():
            raise ValueError(f"{src}: missing; the check runs it on the node")
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, out / rel)
    files = sorted(p for p in out.rglob("*") if p.is_file())
    part_bytes = int(args.part_mib * (1 << 20))
    entries = []
    sums = []
    joins = []
    for f in files:
        rel = f.relative_to(out).as_posix()
        digest, size = sha256(f), f.stat().st_size
        entry: dict[str, Any] = {"name": rel, "sha256": digest, "bytes": size}
        sums.append(f"{digest}  {rel}")
        if size > part_bytes:
            parts = split(f, part_bytes)
            entry["parts"] = [{"name": p.relative_to(out).as_posix(), "sha256": sha256(p), "bytes": p.stat().st_size} for p in parts]
            joins.append(f"cat {' '.join(p['name'] for p in entry['parts'])} > {rel}")
        entries.append(entry)
    manifest = {
        "kit_for": {"python": args.python, "platform": "linux x86_64 (manylinux)", "tactile": core.VERSION},
        "part_bytes": part_bytes,
        "files": entries,
        "node_has": chosen.node,
        "runs_with": chosen.runs_with,
        "install": "bash install.sh TARGET",
    }
    atomic_write_bytes(out / "SHA256SUMS", ("\n".join(sums) + "\n").encode())
    atomic_write_bytes(out / "manifest.json", json.dumps(manifest, indent=1).encode())
    script = INSTALL_SH.replace("@PYTHON@", args.python).replace("@JOIN@", "\n".join(joins) or ":")
    atomic_write_bytes(out / "install.sh", script.encode())
    (out / "install.sh").chmod(0o755)
    return manifest


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tactile gpu-kit", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--python", required=True, help="the node's Python, MAJOR.MINOR (e.g. 3.12)")
    p.add_argument("--have", type=Path, help="the node's `pip freeze` (what it has is left out)")
    p.add_argument("--out", type=Path, required=True, help="a new folder for the kit")
    p.add_argument("--part-mib", type=float, default=60.0, help="largest file of the kit, MiB (bigger ones are split)")
    p.add_argument("--requirements", type=Path, required=True, help="the pins (python_worker/requirements.txt)")
    p.add_argument("--worker", type=Path, required=True, help="python_worker/, for the files the check runs")
    p.add_argument("--wheel", action="append", default=[], help="a wheel built here to add (the native module)")
    p.add_argument("--pip", default=sys.executable, help="a Python with pip, to download with")
    args = p.parse_args(argv)
    try:
        manifest = build(args)
    except (ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return core.EXIT_BAD_INPUT
    except RuntimeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    for r in manifest["runs_with"]:
        print(f"gpu kit: the node runs {r['name']} {r['node']} (pinned {r['pinned']})", file=sys.stderr)
    json.dump({k: manifest[k] for k in ("kit_for", "part_bytes", "node_has", "runs_with")} | {"files": len(manifest["files"])}, sys.stdout)
    sys.stdout.write("\n")
    return 0
