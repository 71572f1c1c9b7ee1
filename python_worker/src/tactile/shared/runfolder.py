"""A run folder's files, by the names the Rust core gives them (``tactile._core.run_layout``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tactile.shared import core


@dataclass(frozen=True)
class RunPaths:
    """Every file of a run folder, in one place."""

    root: Path

    @property
    def spec(self) -> Path:
        return self.root / core.run_layout()["spec"]

    @property
    def metrics(self) -> Path:
        return self.root / core.run_layout()["metrics"]

    @property
    def checkpoints(self) -> Path:
        return self.root / core.run_layout()["checkpoints"]

    @property
    def episodes(self) -> Path:
        return self.root / core.run_layout()["episodes"]

    @property
    def evals(self) -> Path:
        return self.root / core.run_layout()["evals"]

    @property
    def result(self) -> Path:
        return self.root / core.run_layout()["result"]

    @property
    def tensorboard(self) -> Path:
        return self.root / core.run_layout()["tensorboard"]

    @property
    def scene(self) -> Path:
        return self.root / core.run_layout()["scene"]

    def rel(self, p: Path) -> str:
        return str(p.relative_to(self.root))
