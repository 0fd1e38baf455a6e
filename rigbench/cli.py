"""The ``rigbench`` command line: a thin shell over the library.

Every command is its options plus one library call. User errors (a bad
file, a bad flag) end in one line on stderr and exit code 1, never a
traceback.
"""

from __future__ import annotations

import importlib
import sys

import typer

from .errors import RigbenchError

__all__ = ["app", "main"]

app = typer.Typer(
    name="rigbench",
    help="Curate rigged 3D assets into a skeleton dataset and score predicted skeletons.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """rigbench: rigged-asset curation and a pinned skeleton benchmark."""


# One module per command under rigbench/commands/, each with register(app).
# Add a line here for a new command; keep the list sorted.
COMMAND_MODULES = (
    "baseline",
    "curate",
    "export",
    "export_inputs",
    "inspect",
    "label",
    "leaderboard",
    "score",
    "split",
    "synth",
    "tokenize",
    "train",  # train + predict (rigbench.models; needs the train extra)
    "train_labeler",  # train-labeler (rigbench.models.labeler; needs the train extra)
)
for _name in COMMAND_MODULES:
    importlib.import_module(f"{__package__}.commands.{_name}").register(app)


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit code.

    SIGINT and SIGTERM end every command the same way, whatever the typer /
    click versions do with a ``KeyboardInterrupt``: one line
    (``rigbench: interrupted``) and status 130 / 143 (``rigbench.interrupts``).
    """
    import signal
    import threading

    from . import interrupts

    if argv is None:  # the console command (a test calling main([...]) starts nothing early)
        from .curation.prestart import early_start_argv

        # `rigbench curate`: the workers' fork server starts before typer parses the command line.
        early_start_argv(sys.argv[1:])
    previous = {sig: signal.getsignal(sig) for sig in interrupts.SIGNALS}
    interrupts.install()
    try:
        return _run(argv, interrupts)
    finally:  # main() called from Python (tests, notebooks) leaves the caller's handlers as they were
        if threading.current_thread() is threading.main_thread():
            for sig, handler in previous.items():
                if handler is not None:
                    signal.signal(sig, handler)


def _run(argv: list[str] | None, interrupts) -> int:
    command = typer.main.get_command(app)
    try:
        rv = command.main(args=argv, prog_name="rigbench", standalone_mode=False)
    except interrupts.Interrupted as err:
        print(interrupts.message(), file=sys.stderr)
        return interrupts.exit_code(err.signum)
    except KeyboardInterrupt:  # raised by hand, or before the handler was installed
        print(interrupts.message(), file=sys.stderr)
        return 130
    except RigbenchError as err:
        print(f"rigbench: error: {err}", file=sys.stderr)
        return 1
    except typer.Exit as err:
        return err.exit_code
    except typer.Abort:
        print("rigbench: aborted", file=sys.stderr)
        return 1
    except typer.TyperException as err:  # usage errors: unknown flag, missing argument
        if type(err).__name__ == "NoArgsIsHelpError":  # typer already printed the help
            return 0
        message = err.format_message() if hasattr(err, "format_message") else str(err)
        print(f"rigbench: error: {message}", file=sys.stderr)
        return 1
    # Non-standalone click returns an explicit ``Exit``'s code as a value (and
    # some typer versions turn Ctrl-C into ``Exit(130)``): keep it, never drop it.
    return rv if isinstance(rv, int) and not isinstance(rv, bool) else 0


if __name__ == "__main__":
    sys.exit(main())
