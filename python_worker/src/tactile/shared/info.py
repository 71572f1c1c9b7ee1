"""``python -m tactile info``: versions and catalog hash as one JSON object (for ``tactile doctor``);
``gpu-info``: torch's CUDA view and the Warp report the caller passes in (``tactile.__main__`` gives
``tactile.sim.physics_warp.warp_report``)."""

from __future__ import annotations

import importlib.metadata
import json
import platform
import sys
from collections.abc import Callable


def versions() -> dict[str, str]:
    """Versions of the packages a result depends on ("missing" where absent)."""
    out = {"python": platform.python_version()}
    for dist in ["tactile", "mujoco", "mujoco-warp", "warp-lang", "gymnasium", "gymnasium-robotics", "torch", "rl-games", "numpy", "mcap"]:
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "missing"
    return out


def main() -> int:
    info: dict[str, object] = {"executable": sys.executable, "versions": versions()}
    try:
        from tactile import _core
        from tactile.shared import core

        info["native"] = {"version": _core.VERSION, "catalog_hash": core.catalog_hash(), "protocol": _core.PROTOCOL_VERSION}
    except ImportError as e:  # the native module is missing or built for another interpreter
        info["native"] = {"error": str(e)}
    try:
        import mujoco

        info["mujoco_version"] = mujoco.__version__
    except ImportError as e:
        info["mujoco_version"] = f"missing: {e}"
    print(json.dumps(info))
    return 0


def gpu(warp_report: Callable[[], dict[str, object]]) -> dict[str, object]:
    """What ``tactile doctor`` reports about GPUs: torch's CUDA view, and ``warp_report()`` (Warp's
    devices and driver, and whether a Warp kernel compiles and runs on each device), or its error."""
    out: dict[str, object] = {}
    try:
        import torch

        cuda = torch.cuda.is_available()
        out["torch"] = {
            "cuda_available": cuda,
            "cuda_build": torch.version.cuda,
            "devices": [torch.cuda.get_device_name(i) for i in range(torch.cuda.device_count())] if cuda else [],
        }
    except Exception as e:  # a broken torch is reported, not raised: doctor goes on
        out["torch"] = {"error": str(e)}
    try:
        out["warp"] = warp_report()
    except Exception as e:  # reported as the torch part is: doctor goes on
        out["warp"] = {"error": str(e)}
    return out


def main_gpu(warp_report: Callable[[], dict[str, object]]) -> int:
    print(json.dumps(gpu(warp_report)))
    return 0
