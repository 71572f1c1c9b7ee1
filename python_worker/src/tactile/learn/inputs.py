"""What one worker run starts from: its run folder (``RunPaths``, names from the Rust core), the
validated spec with its task and learner settings parsed once (``RunInputs``), the environment it
builds, and the stop flag set by SIGTERM/SIGINT."""

from __future__ import annotations

import os
import signal
import sys
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from tactile.learn.learner import LearnerConfig
from tactile.shared import core
from tactile.shared.protocol_io import Protocol
from tactile.shared.runfolder import RunPaths
from tactile.sim.task import TaskConfig

EnvFactory = Callable[..., Any]
"""``(object_spec, regions, tactile_slots, num_envs, seed, task) -> BatchEnv`` with ``task`` a
``TaskConfig``."""


class BadInput(Exception):
    """The spec or the run folder is unusable; the message names the problem and the fix."""


@dataclass(frozen=True)
class RunInputs:
    """A run's validated spec and its settings, each parsed once."""

    spec: dict[str, Any]
    task: TaskConfig
    learner: LearnerConfig

    @property
    def seed(self) -> int:
        return int(self.spec["seed"])

    @property
    def run_id(self) -> str:
        return str(self.spec["run_id"])

    def recording_metadata(self) -> dict[str, Any]:
        """What every recorded episode of the run carries (MCAP metadata ``tactile.run``)."""
        return {"run_id": self.run_id, "config": self.spec["config"], "object": self.spec["object"], "seed": self.seed}

    def make_env(self, factory: EnvFactory, num_envs: int, seed: int) -> Any:
        """The run's env with ``num_envs`` environments."""
        return factory(
            object_spec=self.spec["object"],
            regions=list(self.spec["config"]["regions"]),
            tactile_slots=int(self.spec["tactile_slots"]),
            num_envs=num_envs,
            seed=seed,
            task=self.task,
        )


def read_spec(paths: RunPaths) -> RunInputs:
    """The validated spec (schema, object, settings: all checked by the Rust core) and its
    settings; ``BadInput`` otherwise."""
    if not paths.root.is_dir():
        raise BadInput(f"run folder {paths.root} does not exist; create it and write spec.json (`tactile run` does)")
    if not paths.spec.is_file():
        raise BadInput(f"{paths.spec} is missing; `tactile run` writes it, or pass the folder that holds it")
    try:
        text = paths.spec.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise BadInput(f"{paths.spec}: cannot read it ({e}); check its permissions and encoding") from e
    try:
        spec = core.load_spec(text)
    except ValueError as e:
        raise BadInput(f"{paths.spec}: {e}; fix the file or rerun `tactile run` to rewrite it") from e
    return RunInputs(spec, TaskConfig(spec["task"]), LearnerConfig(spec["learner"]))


def check_writable(paths: RunPaths) -> None:
    """``BadInput`` unless files can be created in the run folder."""
    probe = paths.root / f".write-probe-{os.getpid()}"
    try:
        with open(probe, "w") as f:
            f.write("ok")
        probe.unlink()
    except OSError as e:
        raise BadInput(f"run folder {paths.root} is not writable ({e.strerror}); fix its permissions or free disk space") from e


def default_env_factory() -> EnvFactory:
    """``tactile.sim.factory.make_batch_env``."""
    from tactile.sim.factory import make_batch_env

    return make_batch_env


class StopFlag:
    """Set by SIGTERM/SIGINT, or by a closed stdout (the orchestrator gone); the loop checks it
    at epoch boundaries and inside evaluations."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.orchestrator_gone = False
        self._old: dict[int, Any] = {}

    def lost_stdout(self) -> None:
        """The orchestrator's end of stdout closed."""
        self.orchestrator_gone = True

    def reason(self) -> str:
        """What stopped the run, in words."""
        if self.signum is not None:
            return signal.Signals(self.signum).name
        return "a closed stdout (the orchestrator is gone)" if self.orchestrator_gone else "signal"

    def install(self) -> None:
        for s in (signal.SIGTERM, signal.SIGINT):
            self._old[s] = signal.signal(s, self._handle)

    def restore(self) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()

    def _handle(self, signum: int, frame: Any) -> None:
        self.signum = signum
        print(f"received {signal.Signals(signum).name}: stopping after this epoch", file=sys.stderr)

    @property
    def set(self) -> bool:
        return self.signum is not None or self.orchestrator_gone


def guarded(proto: Protocol, stop: StopFlag, command: Callable[[], int]) -> int:
    """Run a worker command with the stop flag installed; its outcome as an exit code and, on
    failure, one ``error`` line: ``bad_input`` (exit 2, not retried) or ``crash`` (exit 1, with the
    traceback on stderr)."""
    stop.install()
    try:
        return command()
    except BadInput as e:
        proto.emit("error", message=str(e), kind="bad_input")
        return core.EXIT_BAD_INPUT
    except Exception as e:
        traceback.print_exc(file=sys.stderr)
        proto.emit("error", message=f"{type(e).__name__}: {e} (traceback on stderr)", kind="crash")
        return 1
    finally:
        stop.restore()
