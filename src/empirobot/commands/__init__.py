"""Sub-commands of `empirobot`, one module per group; `register_all` adds them to the app.

One way to register: each module in MODULES declares

    GROUP = "bpnet"                      # or None: its commands are top-level
    GROUP_HELP = "The BPnet simulator..."
    COMMANDS = {"train": train, "predict": predict}   # command name -> plain function

and `register_all` adds every command, each run inside `_common.mapped_errors` (the one
place that turns user errors into a line and an exit code). Command functions declare
their options as ``option(type, "--flag", help=...)`` with the shared types of
`empirobot.commands._common`.
"""

from __future__ import annotations

import importlib
import inspect
import re
from types import ModuleType

import typer

from empirobot.commands._common import user_errors

MODULES: tuple[str, ...] = ("identify", "hardware", "bpnet", "sim", "art1", "robot", "serve")


def register_module(app: typer.Typer, module: ModuleType) -> None:
    """Add one command module's COMMANDS to ``app`` (under its GROUP when it has one)."""
    target = app
    group = getattr(module, "GROUP", None)
    if group:
        target = typer.Typer(
            name=group, help=getattr(module, "GROUP_HELP", None), no_args_is_help=True
        )
        app.add_typer(target, name=group)
    for name, func in module.COMMANDS.items():
        target.command(name, help=_help(func))(user_errors(func))


def _help(func: object) -> str:
    """A command's docstring as its --help text: lines of one paragraph joined (this typer
    keeps single line breaks, which wrap oddly), paragraphs and lists kept."""
    doc = inspect.cleandoc(getattr(func, "__doc__", None) or "")
    return re.sub(r"(?<!\n)\n(?![\n -])", " ", doc)


def register_all(app: typer.Typer, only: tuple[str, ...] = MODULES) -> None:
    """Import each command module in ``only`` (default MODULES) and add its commands."""
    for name in only:
        register_module(app, importlib.import_module(f"empirobot.commands.{name}"))
