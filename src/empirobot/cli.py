"""The `empirobot` command. Thin: parse, call the library, print.

Each group of sub-commands lives in `empirobot.commands.<name>` and declares its
COMMANDS; `register_all` adds them all here. Command modules import only typer at module
level and do their heavy imports (numpy, OpenCV, matplotlib) inside the command functions,
so `empirobot --help` is fast.
"""

from __future__ import annotations

import os
import sys
from typing import Annotated

# The nets solve small (a few hundred) linear systems: one BLAS thread is fastest for them,
# and several fight each other on a loaded machine. Set before numpy is first imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import typer  # noqa: E402

from empirobot import __version__  # noqa: E402
from empirobot.commands import register_all  # noqa: E402

app = typer.Typer(
    name="empirobot",
    help="A learning pick-and-place robot: camera, ART-1, backprop nets, empirical control.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"empirobot {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="Print the version and exit.", callback=_version, is_eager=True
        ),
    ] = False,
) -> None:
    """empirobot: see, identify, act, test, learn."""


register_all(app)


def main() -> None:
    """Console entry point. Every command already maps user errors (`register_all`); an
    error raised around them (while the app starts) goes through the same `user_message`."""
    from empirobot.commands._common import echo_error

    try:
        app(prog_name="empirobot")
    except (Exception, KeyboardInterrupt) as exc:
        code = echo_error(exc)
        if code is None:
            raise
        sys.exit(code)
