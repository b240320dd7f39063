"""The `empirobot` command. Thin: parse, call the library, print.

Each group of sub-commands lives in `empirobot.commands.<name>` and registers itself here
with one line. Command modules import only typer at module level and do their heavy imports
(numpy, OpenCV, matplotlib) inside the command functions, so `empirobot --help` is fast.
"""

from __future__ import annotations

import os
import sys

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
    version: bool = typer.Option(
        False, "--version", help="Print the version and exit.", callback=_version, is_eager=True
    ),
) -> None:
    """empirobot: see, identify, act, test, learn."""


register_all(app)


def main() -> None:
    """Console entry point: user errors print one line on stderr and exit 1."""
    from empirobot.errors import EmpirobotError

    try:
        app(prog_name="empirobot")
    except EmpirobotError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
