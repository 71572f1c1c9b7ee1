"""Protocol lines on the real stdout; everything else (Python prints, C-level writes) to stderr.

``protocol_stdout()`` duplicates file descriptor 1 for the protocol, then points fd 1 and
``sys.stdout`` at stderr for the duration, so a library that prints (rl_games does) or a C
extension that writes to fd 1 cannot corrupt the JSON-lines stream the orchestrator parses.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
from collections.abc import Callable, Iterator
from typing import Any, TextIO

from tactile.shared import core


class Protocol:
    """Writes protocol events (checked by ``core.encode_event``) as flushed lines.

    A closed stdout means the orchestrator is gone (killed, or its machine lost): the line is
    dropped, ``closed`` is set and ``on_closed`` is called once, so the trainer stops after the
    epoch and checkpoints it instead of dying of ``BrokenPipeError`` (tactile run resumes it)."""

    def __init__(self, stream: TextIO, on_closed: Callable[[], None] | None = None) -> None:
        self._out = stream
        self.closed = False
        self.on_closed = on_closed

    def _write(self, line: str) -> None:
        if self.closed:
            return
        try:
            self._out.write(line + "\n")
            self._out.flush()
        except (BrokenPipeError, ConnectionResetError, ValueError) as e:
            # ValueError: the stream object itself was closed.
            self.closed = True
            print(f"the orchestrator's end of stdout is closed ({type(e).__name__}): stopping after this epoch", file=sys.stderr)
            if self.on_closed is not None:
                self.on_closed()

    def emit(self, event: str, **fields: Any) -> str:
        """Encode, write and flush one event line; returns the line."""
        line = core.encode_event(event, **fields)
        self._write(line)
        return line

    def write_json(self, text: str) -> None:
        """A non-event JSON line (the ``evaluate`` summary)."""
        self._write(text)


@contextlib.contextmanager
def protocol_stdout() -> Iterator[Protocol]:
    """A ``Protocol`` on the real stdout, with stdout redirected to stderr meanwhile."""
    sys.stdout.flush()
    try:
        real_fd = os.dup(1)
    except OSError:  # no fd 1 (embedded); fall back to the Python object
        yield Protocol(sys.stdout)
        return
    saved_stdout = sys.stdout
    os.dup2(2, 1)
    stream = io.TextIOWrapper(os.fdopen(real_fd, "wb", buffering=0), encoding="utf-8", line_buffering=True, write_through=True)
    sys.stdout = sys.stderr
    try:
        yield Protocol(stream)
    finally:
        sys.stdout = saved_stdout
        sys.stderr.flush()
        os.dup2(real_fd, 1)
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing more to say
            stream.close()
