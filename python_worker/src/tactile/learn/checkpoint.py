"""Checkpoint files of a run (``checkpoints/epoch-XXXXX.pt``, the core's names), written atomically,
latest two kept.

A checkpoint is one ``torch.save`` dict (see ``tactile.learn.trainer.Trainer.state``): policy and
optimiser, normalisers, rl_games counters, rollout state, RNG states, env state and the epoch.
"""

from __future__ import annotations

import os
import sys
import zipfile
from pathlib import Path
from typing import Any

import torch

from tactile.shared import core
from tactile.shared.fsio import fsync_dir

KEEP = 2
"""Checkpoints kept (the newest ones)."""

def path_for(directory: Path, epoch: int) -> Path:
    """``directory/epoch-XXXXX.pt``."""
    return directory / core.checkpoint_file(epoch)


def list_checkpoints(directory: Path) -> list[tuple[int, Path]]:
    """(epoch, path) of the checkpoint files, oldest first."""
    if not directory.is_dir():
        return []
    out = []
    for p in directory.iterdir():
        epoch = core.checkpoint_epoch(p.name)
        if epoch is not None:
            out.append((epoch, p))
    return sorted(out)


def save(directory: Path, epoch: int, state: dict[str, Any], keep: int = KEEP) -> Path:
    """Write ``state`` as the checkpoint of ``epoch`` (temp file, fsync, rename), prune old ones."""
    directory.mkdir(parents=True, exist_ok=True)
    final = path_for(directory, epoch)
    tmp = directory / f".{final.name}.tmp-{os.getpid()}"
    with open(tmp, "wb") as f:
        torch.save(state, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, final)
    fsync_dir(directory)
    for _, old in list_checkpoints(directory)[:-keep]:
        try:
            old.unlink()
        except OSError as e:  # an old checkpoint left behind costs disk, not correctness
            print(f"warning: could not remove the old checkpoint {old}: {e}", file=sys.stderr)
    return final


def load(path: Path) -> dict[str, Any]:
    """Read a checkpoint (our own files: full unpickling)."""
    return torch.load(path, map_location="cpu", weights_only=False)


def damage(path: Path) -> str | None:
    """What is wrong with a checkpoint file, or ``None``: ``torch.save`` writes a zip archive
    whose every entry carries the CRC-32 of its bytes, recorded when it was written; every entry
    is read back and checked against it (``torch.load`` does not check, and would resume from a
    flipped bit in a tensor)."""
    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
    except (OSError, zipfile.BadZipFile, EOFError, RuntimeError, ValueError) as e:
        return f"not a whole checkpoint archive ({e})"
    return None if bad is None else f"its entry {bad} does not match the CRC-32 recorded when it was written (changed bytes)"


def load_latest(directory: Path) -> tuple[Path, dict[str, Any]] | None:
    """The newest whole checkpoint: one whose bytes fail their recorded checksums, or that does
    not load, falls back to the previous one, with a warning naming the file."""
    for _, p in reversed(list_checkpoints(directory)):
        wrong = damage(p)
        if wrong is not None:
            print(f"warning: checkpoint {p}: {wrong}; resuming from the one before", file=sys.stderr)
            continue
        try:
            return p, load(p)
        except Exception as e:  # a foreign file: try the older one
            print(f"warning: cannot read checkpoint {p}: {e}; resuming from the one before", file=sys.stderr)
    return None
