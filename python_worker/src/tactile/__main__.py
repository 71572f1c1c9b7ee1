"""``python -m tactile COMMAND``: the worker's commands.

- ``train --run-dir DIR``: train one run from ``DIR/spec.json`` (progress as JSON lines on stdout).
- ``evaluate --run-dir DIR [--episodes N] [--record]``: evaluate the latest checkpoint.
- ``env-check [--object NAME] [--regions LIST] [--backend mujoco|warp] [--device cpu|cuda] [--json] [--render FILE.png]``: drop the object on
  the open hand and print the region readings.
- ``hold-region [--object NAME ...]``: measure where objects come to rest on the hand.
- ``view RUN_DIR ...``: log recorded episodes to the Rerun viewer (what ``tactile view`` runs).
- ``paint-hand --jobs FILE.json``: render the hand with regions coloured by value (``tactile report``).
- ``gpu-kit --python 3.12 --have FREEZE --out DIR ...``: the offline kit for a GPU node (what
  ``tactile gpu kit`` runs; ``tactile.gpu.kit``).
- ``info``: versions and catalog hash as JSON (used by ``tactile doctor``).
- ``gpu-info``: torch's CUDA devices, Warp's devices and driver, and a kernel compiled on each, as
  JSON (``tactile doctor``).
- ``gpu-check --out DIR --minutes M [--device cuda|cpu] ...``: the bounded check of the GPU half on
  an offline node, one JSON (``tactile.gpu.check``).

The orchestrator runs only ``python -m tactile <command>``, so modules can move without it knowing.
"""

from __future__ import annotations

import argparse
import sys


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m tactile", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("train", help="train one run from DIR/spec.json")
    t.add_argument("--run-dir", required=True, help="run folder holding spec.json")

    e = sub.add_parser("evaluate", help="evaluate the latest checkpoint of a run")
    e.add_argument("--run-dir", required=True)
    e.add_argument("--episodes", type=int, default=10)
    e.add_argument("--record", action="store_true", help="record the episodes as MCAP under DIR/episodes/")

    c = sub.add_parser("env-check", help="drop the object on the open hand and print region readings")
    c.add_argument("--object", default=None, help="catalog object name (default: the core's default object)")
    c.add_argument("--regions", default="all", help="comma-separated region or group names")
    c.add_argument("--json", action="store_true")
    c.add_argument("--render", metavar="FILE.png")
    c.add_argument("--settle-s", type=float, default=1.0, help="simulated seconds to settle")
    c.add_argument("--backend", choices=["mujoco", "warp"], default="mujoco", help="physics engine (task.physics)")
    c.add_argument("--device", choices=["cpu", "cuda"], default="cpu", help="Warp device of --backend warp (task.device)")

    h = sub.add_parser("hold-region", help="measure where objects come to rest on the hand (the catalog's hold_region)")
    h.add_argument("--object", nargs="+", default=None, help="catalog object names (default: the core's default object)")
    h.add_argument("--drops", type=int, default=128)
    h.add_argument("--settle-s", type=float, default=3.0)
    h.add_argument("--seed", type=int, default=0)
    h.add_argument("--json", action="store_true")

    sub.add_parser("view", help="log episodes to the Rerun viewer (`tactile view`; arguments: `view --help`)", add_help=False)
    sub.add_parser("gpu-kit", help="the offline kit for a GPU node (`tactile gpu kit`; arguments: `gpu-kit --help`)", add_help=False)
    sub.add_parser("paint-hand", help="render the hand with regions coloured by value (`tactile report`)", add_help=False)
    sub.add_parser("info", help="versions and catalog hash as JSON")
    sub.add_parser("gpu-info", help="GPU, driver, CUDA and Warp as JSON, with a kernel compiled on each device")
    sub.add_parser("gpu-check", help="the bounded check of the GPU half on an offline node (arguments: `gpu-check --help`)", add_help=False)
    return p


def _warp_report() -> dict[str, object]:
    """Warp's part of ``gpu-info``, imported when asked for (an import error is reported in it)."""
    from tactile.sim.physics_warp import warp_report

    return warp_report()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    # commands with their own argument parsers get the rest of the command line
    if argv[:1] == ["view"]:
        from tactile.episodes.viewer import main as view

        return view(argv[1:])
    if argv[:1] == ["gpu-kit"]:
        from tactile.gpu.kit import main as gpu_kit

        return gpu_kit(argv[1:])
    if argv[:1] == ["paint-hand"]:
        from tactile.episodes.handforces import main as paint_hand

        return paint_hand(argv[1:])
    if argv[:1] == ["gpu-check"]:
        from tactile.gpu.check import main as gpu_check

        return gpu_check(argv[1:])
    args = _parser().parse_args(argv)
    if args.command == "train":
        from tactile.learn.train import main_train

        return main_train(args)
    if args.command == "evaluate":
        from tactile.learn.evaluate import main_evaluate

        return main_evaluate(args)
    if args.command == "env-check":
        from tactile.sim.envcheck import main as env_check

        return env_check(args)
    if args.command == "hold-region":
        from tactile.sim.holdregion import main as hold_region

        return hold_region(args)
    if args.command == "gpu-info":
        from tactile.shared.info import main_gpu

        return main_gpu(_warp_report)
    if args.command == "info":
        from tactile.shared.info import main as info

        return info()
    from tactile.shared import core  # the native module only past `info`, which reports it missing

    return core.EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
