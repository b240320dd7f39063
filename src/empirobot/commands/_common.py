"""What every command module shares: the one error mapping, the shared option types and
the consoles.

Errors: `empirobot.errors.user_message` is the one place that turns an error the user can
fix into one line and an exit code; anything else is a bug and keeps its traceback.
`register_all` (empirobot.commands) runs every command inside `mapped_errors`.

Options are declared one way: ``name: option(type, "--flag", help=...) = default``
(`option`, `argument`), with the shared types below for what several commands take (a
seed, a bounded count, a finite number, a grey threshold, a profile).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import wraps
from typing import Annotated, Any, TypeVar

import typer

from empirobot.errors import user_message

F = TypeVar("F", bound=Callable[..., Any])

MAX_SEED = 2**31 - 1
"""Seeds are 0..MAX_SEED (scene seeds are derived from them by adding offsets)."""


# ----------------------------------------------------------------------------- errors


def echo_error(exc: BaseException) -> int | None:
    """Print `user_message`'s line for ``exc`` on stderr and return its exit code; None for
    a bug (the caller re-raises it, traceback and all)."""
    mapped = user_message(exc)
    if mapped is None:
        return None
    line, code = mapped
    if line:
        typer.echo(line, err=True)
    return code


@contextmanager
def mapped_errors() -> Iterator[None]:
    """Run a command: an error the user can fix ends it with `user_message`'s line and code."""
    try:
        yield
    except (Exception, KeyboardInterrupt) as exc:
        code = echo_error(exc)
        if code is None:
            raise
        raise typer.Exit(code) from None


def user_errors(func: F) -> F:
    """Decorator: run ``func`` inside `mapped_errors` (one line and an exit code, never a
    traceback). `register_all` applies it to every command; applying it twice is harmless."""
    if getattr(func, "__empirobot_mapped__", False):
        return func

    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with mapped_errors():
            return func(*args, **kwargs)

    wrapper.__empirobot_mapped__ = True  # type: ignore[attr-defined]
    return wrapper  # type: ignore[return-value]


# ----------------------------------------------------------------------------- options


def option(kind: Any, *names: str, **kw: Any) -> Any:
    """The type of an option: ``Annotated[kind, typer.Option(*names, **kw)]``, e.g.
    ``out: option(Path, "--out", help="Folder for the results.") = Path("out")``."""
    return Annotated[kind, typer.Option(*names, **kw)]


def argument(kind: Any, **kw: Any) -> Any:
    """The type of a positional argument: ``Annotated[kind, typer.Argument(**kw)]``."""
    return Annotated[kind, typer.Argument(**kw)]


def seed_option(help: str = "Random seed, 0..2147483647.") -> Any:
    """The type of a ``--seed`` option: an integer 0..MAX_SEED (a negative seed is a usage
    error naming the range)."""
    return Annotated[int, typer.Option("--seed", min=0, max=MAX_SEED, help=help)]


SeedOption = seed_option()
"""``seed: SeedOption = 0`` in any command (demo, learn, run, sim, bpnet...)."""


def count_option(flag: str, help: str, *, max: int, min: int = 1) -> Any:
    """The type of a count option bounded to ``min..max`` (named in the help and in the
    usage error), e.g. ``count_option("--epochs", "Passes.", max=10**6)``."""
    return Annotated[int, typer.Option(flag, min=min, max=max, help=f"{help} ({min}..{max:,})")]


def _finite_callback(flag: str, lo: float | None, hi: float | None, open_lo: bool) -> Callable:
    def check(value: float | None) -> float | None:
        if value is None:
            return value
        if not math.isfinite(value):
            raise typer.BadParameter(f"must be a finite number, got {value}", param_hint=flag)
        if lo is not None and (value <= lo if open_lo else value < lo):
            raise typer.BadParameter(
                f"must be {'>' if open_lo else '>='} {lo:g}, got {value:g}", param_hint=flag
            )
        if hi is not None and value > hi:
            raise typer.BadParameter(f"must be <= {hi:g}, got {value:g}", param_hint=flag)
        return value

    return check


def finite_option(
    flag: str,
    help: str,
    *,
    min: float | None = None,
    max: float | None = None,
    min_open: bool = False,
    short: str | None = None,
) -> Any:
    """The type of a float option that must be finite (NaN and inf are refused, which
    click's FloatRange lets through) and within [min, max] (``min_open``: > min)."""
    names = (flag, short) if short else (flag,)
    return Annotated[
        float, typer.Option(*names, help=help, callback=_finite_callback(flag, min, max, min_open))
    ]


class Profile(enum.StrEnum):
    """The simulated cell's profile (cell.toml's [sim] profile)."""

    hobby = "hobby"
    benign = "benign"


def profile_option(help: str) -> Any:
    """The type of a ``--profile`` option: hobby or benign (anything else is a usage error
    naming the choices)."""
    return Annotated[Profile, typer.Option("--profile", help=help)]


ThresholdOption = option(int, "--threshold", "-t", min=0, max=256, help="Grey threshold T, 0..256.")


# ----------------------------------------------------------------------------- output


def console(stderr: bool = False):  # -> rich.console.Console
    """A rich console (imported lazily to keep `--help` fast)."""
    from rich.console import Console

    return Console(stderr=stderr, highlight=False)
