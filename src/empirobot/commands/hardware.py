"""`empirobot teach`, `doctor`, `calibrate` and `twin`: a person with a real arm (or
the simulated one, or the twin). Thin: parse the options, call empirobot.hardware (jog,
doctor, twin, rehearsal), empirobot.robot.calibration and the learning robot, print.

Keys are read from the terminal one at a time, or from scripted lines when stdin is not a
terminal (empirobot.robot.keys). Ctrl-C, SIGTERM and SIGHUP in any command send STOP to the
arm's channels before exiting (empirobot.robot.safety).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from empirobot.commands._common import (
    console,
    count_option,
    finite_option,
    seed_option,
    user_errors,
)
from empirobot.commands.serve import DashboardOpt, DashHostOpt, DashPortOpt

PortOpt = Annotated[
    str | None, typer.Option("--port", help="SSC-32 serial port, e.g. /dev/ttyUSB0 or COM3")
]
CellOpt = Annotated[
    Path | None, typer.Option("--cell", help="cell.toml (default: the built-in cell)")
]
BaudOpt = Annotated[int, typer.Option("--baud", help="SSC-32 baud rate: 2400/9600/38400/115200")]
ArmOpt = Annotated[str, typer.Option("--arm", help="sim or ssc32")]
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
CameraOpt = Annotated[
    str,
    typer.Option(
        "--camera",
        help="sim, a device index (0), a folder of images / a video (looped), or an image URL",
    ),
]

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


def _load_config(cell: Path | None) -> Any:
    from empirobot.config import default_cell_config, load_cell_config

    return default_cell_config() if cell is None else load_cell_config(cell)


def _make_arm(kind: str, config: Any, **kw: Any) -> Any:
    """make_arm with bad option values (--arm, --baud) as one clear user error."""
    from empirobot.backends import make_arm
    from empirobot.errors import EmpirobotError

    try:
        return make_arm(kind, config, **kw)
    except (ValueError, TypeError) as exc:
        raise EmpirobotError(f"--arm {kind}: {exc}") from None


def _is_tty(stream: Any) -> bool:
    from empirobot.robot.keys import is_tty

    return is_tty(stream)


# --------------------------------------------------------------------------- teach


def teach_cmd(
    arm_kind: ArmOpt = "sim",
    port: PortOpt = None,
    camera_spec: CameraOpt = "sim",
    cell: CellOpt = None,
    out: Annotated[
        Path, typer.Option("--out", help="CSV of the taught poses (appended to)")
    ] = Path("taught.csv"),
    baud: BaudOpt = 9600,
    seed: SimSeedOpt = 0,
    dashboard: DashboardOpt = False,
    dashboard_host: DashHostOpt = "127.0.0.1",
    dashboard_port: DashPortOpt = 0,
) -> None:
    """Jog the arm with keys and record grasp (A) and place (B) poses for the parts seen."""
    import numpy as np

    from empirobot.backends import make_camera, make_cell
    from empirobot.commands.serve import camera_session
    from empirobot.hardware.jog import (
        TeachState,
        look,
        read_existing,
        teach_keys,
        teach_screen,
        write_rows,
    )
    from empirobot.robot.keys import LINE_END, key_reader
    from empirobot.robot.safety import stopping

    config = _load_config(cell)
    existing = read_existing(out)
    sim = make_cell(config, seed=seed) if "sim" in (arm_kind, camera_spec) else None
    arm = _make_arm(arm_kind, config, port=port, cell=sim, baud=baud)
    camera = make_camera(camera_spec, cell=sim, config=config, loop=True)
    con = console()
    tty = _is_tty(sys.stdin) and con.is_terminal
    where = f" on {port}" if arm_kind == "ssc32" else ""
    dash_cm = camera_session(camera, arm, dashboard, dashboard_host, dashboard_port)
    try:
        with stopping(arm), dash_cm as dash:
            if dash is not None:  # the camera live in a page, STOP there
                arm, camera = dash.arm, dash.camera
            opener = getattr(arm, "open", None)
            if callable(opener):
                opener()
            version = getattr(arm, "version_", None)
            title = f"teach: arm {arm_kind}{where}" + (f" ({version})" if version else "")
            state = TeachState(q=np.asarray(arm.joints()), limits=np.asarray(arm.limits_deg))
            look(state, arm, camera, config)

            def save() -> None:
                write_rows(out, state.rows, existing)

            screen = lambda: teach_screen(state, arm, title, out, camera_spec)  # noqa: E731
            with key_reader() as keys:
                if tty:
                    from rich.live import Live

                    with Live(screen(), console=con, auto_refresh=False) as live:
                        for key in keys:
                            if not teach_keys(state, key, arm, camera, config, save):
                                break
                            live.update(screen(), refresh=True)
                else:
                    con.print(screen())
                    for key in keys:
                        if key in (LINE_END, "\n"):
                            con.print(screen())
                            continue
                        if not teach_keys(state, key, arm, camera, config, save):
                            break
            arm.home()
    finally:
        arm.close()
        camera.close()
    n = len(state.rows)
    con.print(f"recorded {n} pose(s) in {out}" if n else "nothing recorded")


# --------------------------------------------------------------------------- doctor


def doctor_cmd(
    port: PortOpt = None,
    camera_spec: Annotated[
        str | None,
        typer.Option(
            "--camera", help="a device index (0), a folder of images, a video file or an image URL"
        ),
    ] = None,
    cell: CellOpt = None,
    baud: BaudOpt = 9600,
    data: Annotated[
        Path | None,
        typer.Option("--data", help="a robot's data folder: check its database and models"),
    ] = None,
    salvage: Annotated[
        bool,
        typer.Option(
            "--salvage", help="with --data: copy what is intact of a damaged database to a new file"
        ),
    ] = False,
    yes: Annotated[bool, typer.Option("--yes", help="salvage without asking")] = False,
) -> None:
    """Check the board (version, a small move and back), the camera and the data folder;
    say what is wrong and what to do."""
    from rich.markup import escape

    from empirobot.backends import make_camera
    from empirobot.errors import EmpirobotError
    from empirobot.hardware.doctor import Check, doctor_board, doctor_camera, doctor_data
    from empirobot.robot.safety import stopping

    if port is None and camera_spec is None and data is None:
        raise EmpirobotError("doctor needs --port, --camera, --data or some of them")
    if salvage and data is None:
        raise EmpirobotError("--salvage needs --data DIR (the folder of the damaged database)")
    con = console()
    checks: list[Check] = []
    if port is not None or camera_spec is not None:
        config = _load_config(cell)
        if port is not None:
            arm = _make_arm("ssc32", config, port=port, baud=baud)
            with stopping(arm):
                checks += doctor_board(arm)
        if camera_spec is not None:
            checks += doctor_camera(make_camera(camera_spec, config=config), config)
    if data is not None:

        def confirm(question: str) -> bool:
            if yes:
                return True
            con.print(escape(f"{question} [y/N] "), end="", soft_wrap=True)
            answer = sys.stdin.readline().strip().lower()
            return answer in ("y", "yes")

        checks += doctor_data(data, salvage=salvage, confirm=confirm)
    for c in checks:
        mark = {True: "[green]ok  [/]", False: "[red]FAIL[/]", None: "[yellow]note[/]"}[c.ok]
        con.print(f"{mark} {escape(c.name)}: {escape(c.detail)}", soft_wrap=True)
    failed = [c for c in checks if c.ok is False]
    if failed:
        con.print(f"{len(failed)} check(s) failed")
        raise typer.Exit(1)
    con.print("all checks passed")


# --------------------------------------------------------------------------- calibrate


def _jog_range(text: str | None) -> tuple[int, int] | None:
    from empirobot.errors import EmpirobotError
    from empirobot.robot.ssc32 import PULSE_MAX_US, PULSE_MIN_US

    if text is None:
        return None
    try:
        lo, hi = (int(v) for v in text.split(","))
    except ValueError:
        raise EmpirobotError(
            f"--jog-range: expected LO,HI in us (e.g. 900,2100), got {text!r}"
        ) from None
    if not PULSE_MIN_US <= lo < hi <= PULSE_MAX_US:
        raise EmpirobotError(
            f"--jog-range: {lo},{hi} must satisfy {PULSE_MIN_US} <= LO < HI <= {PULSE_MAX_US}"
        )
    return lo, hi


def calibrate_cmd(
    port: Annotated[str, typer.Option("--port", help="SSC-32 serial port, e.g. /dev/ttyUSB0")],
    cell: Annotated[
        Path, typer.Option("--cell", help="cell.toml to update (created if missing)")
    ] = Path("cell.toml"),
    baud: BaudOpt = 9600,
    jog_range: Annotated[
        str | None,
        typer.Option(
            "--jog-range",
            help="LO,HI us: jog every joint within this pulse range instead of within its "
            "limits (you confirm the arm can go there)",
        ),
    ] = None,
) -> None:
    """Jog each joint to 0 deg and to a second angle (+45 deg where its limits allow); record
    its centre and gain in cell.toml, keeping the file's comments."""
    from rich.markup import escape

    from empirobot.config import default_cell_config
    from empirobot.robot.calibration import calibrate_joints, calibration_fixes, write_calibration
    from empirobot.robot.keys import LINE_END, key_reader
    from empirobot.robot.safety import stopping

    window = _jog_range(jog_range)
    con = console()
    if cell.exists():
        config = _load_config(cell)
    else:
        config = default_cell_config()
        con.print(f"{cell} does not exist: starting from the default cell")
    arm = _make_arm("ssc32", config, port=port, baud=baud)
    if window is not None:
        con.print(
            f"jogging every joint within {window[0]}..{window[1]} us, beyond cell.toml's "
            "limits as you asked: keep clear of the arm"
        )
    with key_reader() as keys:
        try:
            with stopping(arm):
                arm.open()
                con.print(f"SSC-32 on {port}: {arm.version_}")
                con.print("Going home first.")
                arm.home()
                servos = calibrate_joints(arm, config, keys, con, jog_range_us=window)
                arm.home()
        finally:
            arm.close()
        if not servos:
            con.print(f"every joint was skipped: {cell} not changed")
            return
        new = config.with_servos({**config.servos, **servos})
        fixes, arm_fixed = calibration_fixes(new)
        apply = False
        if fixes:
            con.print(f"with this calibration, {escape(str(cell))} needs changes before teach:")
            for line in fixes:
                con.print(f"  {escape(line)}", soft_wrap=True)
            con.print("y: make these changes too; any other key: leave them to you")
            apply = next(k for k in keys if k != LINE_END) == "y"
        write_calibration(cell, config, servos, arm_fixed if apply else None)
    con.print(f"wrote the calibration of {', '.join(servos)} to {escape(str(cell))}")
    if fixes and not apply:
        con.print(f"change home and the limits in {escape(str(cell))} as above before teach")
    elif fixes:
        con.print(escape("and the changes to [arm] home_deg / limits_deg above"))


# --------------------------------------------------------------------------- twin


def _twin_config(cell: Path | None) -> Any:
    """The twin's cell: `cell`, or the hobby cell ([sim] profile = "hobby")."""
    from empirobot.config import CellConfig

    return CellConfig.for_profile("hobby") if cell is None else _load_config(cell)


def twin_cmd(
    cell: Annotated[
        Path | None, typer.Option("--cell", help="the twin's cell.toml (default: the hobby cell)")
    ] = None,
    seed: TwinSeedOpt = 0,
    time_scale: TimeScaleOpt = 1.0,
    http_port: Annotated[
        int, typer.Option("--http-port", help="the camera's port on 127.0.0.1 (0: any free)")
    ] = 0,
    link: Annotated[
        Path | None, typer.Option("--link", help="also make this path a symlink to the pty")
    ] = None,
    rehearse: Annotated[
        Path | None,
        typer.Option(
            "--rehearse",
            help="run doctor, calibrate, teach and run --teacher on the twin with a scripted "
            "person, in this folder",
        ),
    ] = None,
    episodes: RehearseEpisodesOpt = 20,
    teach_n: TeachScenesOpt = 6,
) -> None:
    """A twin of the simulated cell: a fake SSC-32 on a pty drives its arm, an HTTP camera
    renders it. Pass the port and camera it prints to doctor, calibrate, teach and run."""
    import contextlib
    import os
    import time

    from rich.markup import escape

    from empirobot.errors import EmpirobotError
    from empirobot.hardware.twin import Twin

    if episodes < 0 or teach_n < 0:
        raise EmpirobotError("--episodes and --teach must be >= 0")
    con = console()
    try:
        twin = Twin(_twin_config(cell), seed=seed, time_scale=time_scale, http_port=http_port)
    except ValueError as exc:
        raise EmpirobotError(str(exc)) from None
    profile = twin.config.sim.profile
    with twin:
        if link is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(link)
            os.symlink(twin.port, link)
        con.print(f"twin of the simulated cell (seed {seed}, profile {profile})")
        con.print(f"serial port: {twin.port}" + (f" (also {link})" if link else ""))
        con.print(f"camera: {twin.camera}")
        try:
            if rehearse is not None:
                from empirobot.hardware.rehearsal import rehearse as run_rehearsal

                result = run_rehearsal(
                    twin, rehearse, episodes=episodes, teach_scenes=teach_n,
                    say=lambda s: con.print(escape(s), soft_wrap=True),
                )  # fmt: skip
                con.print(
                    f"episodes assembled by the twin's truth: {result.episodes_assembled}/"
                    f"{result.episodes}; {result.keys} key lines typed; {result.seconds:.0f} s"
                )
            else:
                con.print(
                    f"  empirobot doctor --port {twin.port} --camera {twin.camera}\n"
                    "Enter here: lay out a new scene (as you would move the parts); "
                    "q or Ctrl-C: stop and report",
                    soft_wrap=True,
                )
                for line in sys.stdin:
                    if line.strip() == "q":
                        break
                    twin.lay_out()
                    con.print("new scene laid out")
                else:
                    while not _is_tty(sys.stdin):  # no terminal (a service): serve until stopped
                        time.sleep(3600)
        except KeyboardInterrupt:
            pass
        finally:
            for line in twin.report().lines_text():
                con.print(escape(line), soft_wrap=True)
            if link is not None:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(link)


GROUP = None
COMMANDS = {
    "teach": arm_command(teach_cmd),
    "doctor": arm_command(doctor_cmd),
    "calibrate": arm_command(calibrate_cmd),
    "twin": arm_command(twin_cmd),
}
