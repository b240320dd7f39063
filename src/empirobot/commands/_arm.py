"""What the arm commands (`teach`, `doctor`, `calibrate`, `twin` in commands.hardware and
`run` in commands.run) share: their option types, `arm_command` (Ctrl-C, SIGTERM and SIGHUP
send STOP to the arm's channels before exiting, empirobot.robot.safety), the cell.toml
they read and the arm they make, with bad option values as one clear line.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import Any, TypeVar

import typer

from empirobot.commands._common import count_option, finite_option, option, seed_option, user_errors

PortOpt = option(str | None, "--port", help="SSC-32 serial port, e.g. /dev/ttyUSB0 or COM3")
CellOpt = option(Path | None, "--cell", help="cell.toml (default: the built-in cell)")
BaudOpt = option(int, "--baud", help="SSC-32 baud rate: 2400/9600/38400/115200")
ArmOpt = option(str, "--arm", help="sim or ssc32")
SimSeedOpt = seed_option("scene seed of the simulated cell, 0..2147483647")
TwinSeedOpt = seed_option("the twin's hidden truth and scenes, 0..2147483647")
TimeScaleOpt = finite_option(
    "--time-scale",
    "multiplies the board's move times (0.1: 10x faster)",
    min=0.0,
    max=100.0,
    min_open=True,
)
EpisodesOpt = count_option("--episodes", "episodes to run", min=0, max=100_000)
RehearseEpisodesOpt = count_option("--episodes", "with --rehearse: episodes", min=0, max=10_000)
TeachScenesOpt = count_option("--teach", "scenes to teach first", min=0, max=1000)
CameraOpt = option(
    str,
    "--camera",
    help="sim, a device index (0), a folder of images / a video (looped), or an image URL",
)

F = TypeVar("F", bound=Callable[..., Any])


def arm_command(func: F) -> F:
    """user_errors, and SIGTERM / SIGHUP handled like Ctrl-C (the arm is stopped on the way
    out); a signal ends the command with one line and status 128 + its number."""

    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from empirobot.robot.safety import SignalStop, stop_signals

        try:
            with stop_signals():
                return func(*args, **kwargs)
        except SignalStop as exc:
            typer.echo(f"stopped by {exc.name}: the arm was sent STOP", err=True)
            raise typer.Exit(128 + exc.signum) from None

    return user_errors(wrapper)  # type: ignore[return-value]


# --------------------------------------------------------------------------- shared


def _make_arm(kind: str, config: Any, **kw: Any) -> Any:
    """make_arm with bad option values (--arm, --baud) as one clear user error."""
    from empirobot.backends import make_arm
    from empirobot.errors import EmpirobotError

    try:
        return make_arm(kind, config, **kw)
    except (ValueError, TypeError) as exc:
        raise EmpirobotError(f"--arm {kind}: {exc}") from None
