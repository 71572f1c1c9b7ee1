"""``python -m tactile train --run-dir DIR``: one run of PPO-LSTM training from ``DIR/spec.json``,
resumable. Protocol lines go to stdout (``tactile.shared.protocol_io``), logs to stderr; the work is
``tactile.learn.trainer.Trainer``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tactile.learn.inputs import EnvFactory, StopFlag, check_writable, default_env_factory, guarded, read_spec
from tactile.learn.trainer import Trainer
from tactile.shared.protocol_io import Protocol, protocol_stdout
from tactile.shared.runfolder import RunPaths


def run_train(run_dir: Path, proto: Protocol, env_factory: EnvFactory | None = None) -> int:
    """The train command without the stdout plumbing (tests call it with a dummy env)."""
    paths = RunPaths(Path(run_dir))
    stop = StopFlag()
    proto.on_closed = stop.lost_stdout

    def train() -> int:
        inputs = read_spec(paths)
        check_writable(paths)
        return Trainer(inputs, paths, proto, env_factory or default_env_factory(), stop).run()

    return guarded(proto, stop, train)


def main_train(args: Any, env_factory: EnvFactory | None = None) -> int:
    """``python -m tactile train --run-dir DIR``."""
    with protocol_stdout() as proto:
        return run_train(Path(args.run_dir), proto, env_factory)
