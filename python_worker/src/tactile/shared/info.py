"""``python -m tactile info``: versions and catalog hash as one JSON object (for ``tactile doctor``)."""

from __future__ import annotations

import importlib.metadata
import json
import platform
import sys


def versions() -> dict[str, str]:
    """Versions of the packages a result depends on ("missing" where absent)."""
    out = {"python": platform.python_version()}
    for dist in ["tactile", "mujoco", "gymnasium", "gymnasium-robotics", "torch", "rl-games", "numpy", "mcap"]:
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
