"""Run ``rigbench.cli.main`` in a subprocess that stops mid-command, for the signal tests.

``python -m tests.interrupt_hook MODULE:ATTR READY -- ARGV...`` replaces
``MODULE.ATTR`` (a function) with one that creates the file READY on its
first call and then sleeps, so the test knows the command is mid-run (its
temporaries exist) when it sends the signal. The command is the real one;
only the moment is pinned. Exits with ``main``'s status.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path


def _pause(real, ready: Path):
    def wrapper(*args, **kwargs):
        if not ready.exists():
            ready.write_text("mid-run\n")
            time.sleep(120)  # the test's signal arrives here
        return real(*args, **kwargs)

    return wrapper


def run(argv: list[str]) -> int:
    target, ready, sep, *command = argv
    assert sep == "--", "usage: python -m tests.interrupt_hook MODULE:ATTR READY -- ARGV..."
    module, _, attr = target.partition(":")
    mod = importlib.import_module(module)
    owner, name = mod, attr
    if "." in attr:  # Class.method
        cls, name = attr.split(".")
        owner = getattr(mod, cls)
    setattr(owner, name, _pause(getattr(owner, name), Path(ready)))
    from rigbench.cli import main

    return main(command)


if __name__ == "__main__":
    sys.exit(run(sys.argv[1:]))
