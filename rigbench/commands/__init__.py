"""CLI commands, one module per command (or command group).

Each module defines ``register(app: typer.Typer) -> None`` and imports its
heavy dependencies inside the command functions, so that ``rigbench --help``
stays fast. ``rigbench/cli.py`` lists the modules in ``COMMAND_MODULES``.
"""
