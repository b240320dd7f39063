"""The arm commands: `empirobot teach`, `doctor`, `calibrate`, `run` and `twin`, for a
person with a real arm (or the simulated one, or the twin). Parse the options (shared
below), call empirobot.hardware (teach_session, doctor, twin), empirobot.robot.calibration
and the learning robot's session (empirobot.learning.folder), print. Keys come from the
terminal one at a time, or from scripted lines when stdin is not a terminal. `arm_command`
runs each with Ctrl-C, SIGTERM and SIGHUP sending STOP to the arm's channels before it
exits (empirobot.robot.safety); bad option values are one clear line.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import Any, TypeVar

import typer

from empirobot.commands._common import (
    console,
    count_option,
    finite_option,
    option,
    seed_option,
    user_errors,
)
from empirobot.commands.serve import DashboardOpt, DashHostOpt, DashPortOpt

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


def teach_cmd(
    arm_kind: ArmOpt = "sim",
    port: PortOpt = None,
    camera_spec: CameraOpt = "sim",
    cell: CellOpt = None,
    out: option(Path, "--out", help="the taught-pose CSV (appended to)") = Path("taught.csv"),
    baud: BaudOpt = 9600,
    seed: SimSeedOpt = 0,
    dashboard: DashboardOpt = False,
    dashboard_host: DashHostOpt = "127.0.0.1",
    dashboard_port: DashPortOpt = 0,
) -> None:
    """Jog the arm with keys and show the grasp of A (a) and the place on B (b), one scene
    at a time; each scene is one row of the taught-pose CSV (as `sim teach` writes)."""
    from contextlib import closing

    from empirobot.backends import make_camera, make_cell
    from empirobot.config import cell_config
    from empirobot.dashboard import watch_camera_if
    from empirobot.hardware.teach_session import teach_session
    from empirobot.robot.keys import is_tty, key_reader
    from empirobot.robot.safety import stopping
    from empirobot.taught import check_appendable

    config = cell_config(cell)
    before = check_appendable(out)  # examples in it (refused here when it is another file)
    sim = make_cell(config, seed=seed) if "sim" in (arm_kind, camera_spec) else None
    arm = _make_arm(arm_kind, config, port=port, cell=sim, baud=baud)
    camera = make_camera(camera_spec, cell=sim, config=config, loop=True)
    con = console()
    live = is_tty(sys.stdin) and con.is_terminal
    at = {"host": dashboard_host, "port": dashboard_port, "say": con.print}
    watch = watch_camera_if(dashboard, camera, arm, **at)
    with closing(arm), closing(camera), stopping(arm), watch as dash, key_reader() as keys:
        if dash is not None:  # the camera live in a page, STOP there
            arm, camera = dash.arm, dash.camera
        teach_session(arm, camera, config, keys, con, out, arm_kind, port, camera_spec, live)
    n = check_appendable(out) - before  # also after STOP on the dashboard
    con.print(f"taught {n} example(s), appended to {out}" if n else "nothing taught")


def doctor_cmd(
    port: PortOpt = None,
    camera_spec: option(
        str | None,
        "--camera",
        help="a device index (0), a folder of images, a video file or an image URL",
    ) = None,
    cell: CellOpt = None,
    baud: BaudOpt = 9600,
    data: option(
        Path | None, "--data", help="a robot's data folder: check its database and models"
    ) = None,
    salvage: option(
        bool,
        "--salvage",
        help="with --data: copy what is intact of a damaged database to a new file",
    ) = False,
    yes: option(bool, "--yes", help="salvage without asking") = False,
) -> None:
    """Check the board (version, a small move and back), the camera and the data folder;
    say what is wrong and what to do."""
    from empirobot.backends import make_camera
    from empirobot.config import cell_config
    from empirobot.errors import EmpirobotError
    from empirobot.hardware import doctor as dr

    if port is None and camera_spec is None and data is None:
        raise EmpirobotError("doctor needs --port, --camera, --data or some of them")
    if salvage and data is None:
        raise EmpirobotError("--salvage needs --data DIR (the folder of the damaged database)")
    con = console()
    config = cell_config(cell) if port is not None or camera_spec is not None else None
    arm = None if port is None else _make_arm("ssc32", config, port=port, baud=baud)
    camera = None if camera_spec is None else make_camera(camera_spec, config=config)
    ask = lambda q: con.print(q, end="", soft_wrap=True, markup=False)  # noqa: E731
    confirm = dr.ask_from(sys.stdin, ask, yes=yes)
    checks = dr.doctor(arm, camera, config, data, salvage=salvage, confirm=confirm)
    for line in dr.report_lines(checks):
        con.print(line, soft_wrap=True)
    if any(c.ok is False for c in checks):
        raise typer.Exit(1)


def calibrate_cmd(
    port: option(str, "--port", help="SSC-32 serial port, e.g. /dev/ttyUSB0"),
    cell: option(Path, "--cell", help="cell.toml to update (created if missing)") = Path(
        "cell.toml"
    ),
    baud: BaudOpt = 9600,
    jog_range: option(
        str | None,
        "--jog-range",
        help="LO,HI us: jog every joint within this pulse range instead of within its "
        "limits (you confirm the arm can go there)",
    ) = None,
) -> None:
    """Jog each joint to 0 deg and to a second angle (+45 deg where its limits allow); record
    its centre and gain in cell.toml, keeping the file's comments."""
    from empirobot.config import cell_config
    from empirobot.robot.calibration import calibration_session, parse_jog_range
    from empirobot.robot.keys import key_reader

    window = parse_jog_range(jog_range)
    config = cell_config(cell if cell.exists() else None)
    arm = _make_arm("ssc32", config, port=port, baud=baud)
    with key_reader() as keys:
        calibration_session(arm, config, cell, keys, console(), port=port, jog_range_us=window)


def twin_cmd(
    cell: option(
        Path | None, "--cell", help="the twin's cell.toml (default: the hobby cell)"
    ) = None,
    seed: TwinSeedOpt = 0,
    time_scale: TimeScaleOpt = 1.0,
    http_port: option(int, "--http-port", help="the camera's port on 127.0.0.1 (0: any free)") = 0,
    link: option(Path | None, "--link", help="also make this path a symlink to the pty") = None,
    rehearse: option(
        Path | None,
        "--rehearse",
        help="run doctor, calibrate, teach and run --teacher on the twin with a scripted "
        "person, in this folder",
    ) = None,
    episodes: RehearseEpisodesOpt = 20,
    teach_n: TeachScenesOpt = 6,
) -> None:
    """A twin of the simulated cell: a fake SSC-32 on a pty drives its arm, an HTTP camera
    renders it. Pass the port and camera it prints to doctor, calibrate, teach and run."""
    from empirobot.config import cell_config
    from empirobot.hardware.twin import Twin, twin_session

    config = cell_config(cell, "hobby")
    with Twin(config, seed=seed, time_scale=time_scale, http_port=http_port) as twin:
        twin_session(twin, console(), sys.stdin, link, rehearse, episodes, teach_n)


def run_cmd(
    arm_kind: ArmOpt = "sim",
    port: PortOpt = None,
    camera_spec: CameraOpt = "sim",
    episodes: EpisodesOpt = 10,
    teacher: option(
        bool, "--teacher", help="a teacher shows the pose after a failed phase (a person: keys)"
    ) = False,
    teach_n: TeachScenesOpt = 6,
    cell: CellOpt = None,
    data: option(Path, "--data", help="the robot's data folder (continued from)") = Path(
        "empirobot-data"
    ),
    baud: BaudOpt = 9600,
    seed: SimSeedOpt = 0,
    dashboard: DashboardOpt = False,
    dashboard_host: DashHostOpt = "127.0.0.1",
    dashboard_port: DashPortOpt = 0,
) -> None:
    """The learning robot: episodes of see, grasp A, place on B, test, learn."""
    from rich.markup import escape

    from empirobot.backends import make_camera, make_cell
    from empirobot.config import cell_config
    from empirobot.dashboard import attach_if
    from empirobot.errors import EmpirobotError, RunStopped
    from empirobot.hardware.jog import JogTeacher, TeachingAbandoned
    from empirobot.learning.folder import (
        EpisodeTally,
        arm_session,
        ensure_folder,
        open_robot,
        person_scenes,
    )
    from empirobot.learning.teaching import SimScenes
    from empirobot.report.terminal import episode_line
    from empirobot.robot.keys import is_tty, key_reader
    from empirobot.robot.safety import stopping
    from empirobot.store import DataFolderLock, ExperienceStore

    if cell is None and (data / "cell.toml").exists():
        cell = data / "cell.toml"
    config = cell_config(cell)
    sim = make_cell(config, seed=seed) if "sim" in (arm_kind, camera_spec) else None
    arm = _make_arm(arm_kind, config, port=port, cell=sim, baud=baud)
    camera = make_camera(camera_spec, cell=sim, config=config, loop=True)
    real = arm_kind != "sim"
    con = console()
    tally = EpisodeTally()
    try:
        ensure_folder(data, "--data")
        with (
            stopping(arm),
            DataFolderLock(data),
            ExperienceStore(data / "experience.sqlite3") as store,
        ):
            getattr(arm, "open", lambda: None)()
            robot = open_robot(arm, camera, config, data, store)
            if robot.trained:
                con.print(
                    f"continuing from {escape(str(data))}: {len(robot.memory)} memory entries"
                )
            at = {"data_dir": data, "host": dashboard_host, "port": dashboard_port}
            dash = attach_if(dashboard, robot, **at, say=con.print, catch=False)
            with key_reader() as keys, dash:
                tty = is_tty(sys.stdin) and con.is_terminal
                show = JogTeacher(robot.arm, keys, con, live=tty) if real else sim.teacher

                def scenes(stream: int, label: str) -> Any:
                    if real:
                        return person_scenes(keys, con.print, label)
                    return SimScenes(sim, seed, stream=stream)

                if not robot.trained and real and not teacher:
                    raise EmpirobotError(
                        f"nothing learned yet in {data}: run with --teacher to show "
                        f"{teach_n} scenes first"
                    )
                runs = arm_session(
                    robot,
                    show,
                    scenes,
                    teach_n=teach_n,
                    episodes=episodes,
                    correct=teacher,
                    say=con.print,
                )
                for result in runs:
                    tally.add(result, robot.px_per_mm())
                    con.print(episode_line(tally.done, result), soft_wrap=True)
            robot.save(data)
            arm.home()
    except TeachingAbandoned as exc:
        raise EmpirobotError(str(exc)) from None
    except RunStopped:  # STOP on the dashboard: the arm was stopped where it was
        con.print(f"{tally.successes}/{tally.done} assemblies succeeded before STOP")
        return
    finally:
        arm.close()
        camera.close()
    con.print(
        f"{tally.successes}/{tally.done} assemblies succeeded; what was learned is in"
        f" {escape(str(data))}"
    )


GROUP = None
COMMANDS = {
    "teach": arm_command(teach_cmd),
    "doctor": arm_command(doctor_cmd),
    "calibrate": arm_command(calibrate_cmd),
    "run": arm_command(run_cmd),
    "twin": arm_command(twin_cmd),
}
