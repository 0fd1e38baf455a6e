"""SIGINT / SIGTERM as one exception, and sections a signal must not cut in two.

``install()`` (done by ``rigbench.cli.main``) makes both signals raise
``Interrupted`` in the main thread. It derives from ``BaseException`` but
not from ``KeyboardInterrupt``, so neither click nor typer turns it into a
return value or an "Aborted!" (their handling differs between versions);
``except Exception`` blocks let it through and ``finally`` blocks run, which
is what leaves a dataset folder resumable. The CLI prints one line and exits
with 128 + the signal number (130 for SIGINT, 143 for SIGTERM).

``deferred()`` marks a critical section (an optimizer step, renaming a set
of files): a signal arriving inside it is held and raised as the section
ends, so the state on disk or in memory is never half-updated. A second
signal while the first is being handled (cleanup that hangs) ends the
process at once with the same line and status.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["Interrupted", "deferred", "exit_code", "install", "message", "process_alive"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_state = {"depth": 0, "pending": None, "raised": False}


class Interrupted(BaseException):
    """The process got SIGINT or SIGTERM (``signum``); the CLI exits 128 + signum."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` still runs: tells a killed run's leftovers (named by its pid) from a live run's."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # someone else's process: alive
    return True


def exit_code(signum: int) -> int:
    """The shell's status for a process ended by ``signum``: 130 (SIGINT), 143 (SIGTERM)."""
    return 128 + int(signum)


def message() -> str:
    """The one line every interrupted command prints on stderr."""
    return "rigbench: interrupted"


def _handler(signum: int, frame: FrameType | None) -> None:
    if _state["raised"]:  # a second signal: cleanup is taking too long, stop now
        sys.stderr.write(message() + "\n")
        sys.stderr.flush()
        os._exit(exit_code(signum))
    if _state["depth"]:
        if _state["pending"] is None:
            _state["pending"] = signum
        return
    _state["raised"] = True
    raise Interrupted(signum)


def install() -> None:
    """Route SIGINT and SIGTERM to ``Interrupted`` (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        return
    _state.update(depth=0, pending=None, raised=False)
    for sig in SIGNALS:
        signal.signal(sig, _handler)


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT / SIGTERM until the block ends, then raise ``Interrupted`` (see the module doc).

    A no-op when ``install`` was not called (a library caller keeps its own
    handlers: Python's ``KeyboardInterrupt`` then arrives as usual).
    """
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
    if _state["depth"] == 0 and _state["pending"] is not None:
        signum, _state["pending"] = _state["pending"], None
        _state["raised"] = True
        raise Interrupted(signum)
