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

    def episode_files(self) -> list[tuple[int, int, Path]]:
        """``(epoch, episode, path)`` of every finished episode file in ``episodes``, sorted (the
        core's names; unfinished ``.tmp`` files and anything else left out)."""
        if not self.episodes.is_dir():
            return []
        out = []
        for p in self.episodes.iterdir():
            found = core.parse_episode_file(p.name)
            if found is not None and p.is_file():
                out.append((found[0], found[1], p))
        return sorted(out)

    def unfinished_episodes(self) -> list[Path]:
        """Episode files a recorder left unfinished (``<name>.tmp``: the recording was interrupted)."""
        if not self.episodes.is_dir():
            return []
        return sorted(p for p in self.episodes.iterdir() if p.name.endswith(".tmp") and core.parse_episode_file(p.name[: -len(".tmp")]) is not None)

    def rel(self, p: Path) -> str:
        return str(p.relative_to(self.root))
