"""`empirobot run`: the learning robot's episodes on a real arm (or the simulated one),
with a teacher to show the first scenes and to correct failures. Its options are those of
the other arm commands (`empirobot.commands.hardware`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from empirobot.commands._common import console
from empirobot.commands.hardware import (
    ArmOpt,
    BaudOpt,
    CameraOpt,
    CellOpt,
    EpisodesOpt,
    PortOpt,
    SimSeedOpt,
    TeachScenesOpt,
    _is_tty,
    _load_config,
    _make_arm,
    arm_command,
)
from empirobot.commands.serve import DashboardOpt, DashHostOpt, DashPortOpt


def _episode_line(i: int, r: Any) -> str:
    def phase(name: str, ph: Any) -> str:
        if ph is None:
            return f"{name} -"
        fix = f", corrected in {ph.servo_moves} move(s)" if ph.corrected else ""
        return (
            f"{name} {ph.chosen.source} r={ph.chosen.reliability:.2f} "
            f"err {ph.error_before_px:.1f} -> {ph.error_after_px:.1f} px{fix}"
            + ("" if ph.ok else " FAILED")
        )

    from rich.markup import escape

    verdict = "[green]A on B[/]" if r.success else f"[red]failed[/] ({escape(r.note)})"
    return f"episode {i}: {verdict}; {phase('grasp', r.grasp)}; {phase('place', r.place)}"


def run_cmd(
    arm_kind: ArmOpt = "sim",
    port: PortOpt = None,
    camera_spec: CameraOpt = "sim",
    episodes: EpisodesOpt = 10,
    teacher: Annotated[
        bool,
        typer.Option(
            "--teacher", help="a teacher shows the pose after a failed phase (a person: keys)"
        ),
    ] = False,
    teach_n: TeachScenesOpt = 6,
    cell: CellOpt = None,
    data: Annotated[
        Path, typer.Option("--data", help="the robot's data folder (continued from)")
    ] = Path("empirobot-data"),
    baud: BaudOpt = 9600,
    seed: SimSeedOpt = 0,
    dashboard: DashboardOpt = False,
    dashboard_host: DashHostOpt = "127.0.0.1",
    dashboard_port: DashPortOpt = 0,
) -> None:
    """The learning robot: episodes of see, grasp A, place on B, test, learn."""
    from rich.markup import escape

    from empirobot.backends import make_camera, make_cell
    from empirobot.commands.serve import dashboard_session
    from empirobot.errors import EmpirobotError, RunStopped
    from empirobot.hardware.jog import JogTeacher, TeachingAbandoned
    from empirobot.learning.robot import LearningRobot
    from empirobot.learning.teaching import (
        AUTONOMOUS,
        TAUGHT,
        NoMoreScenes,
        PersonScenes,
        SimScenes,
        run_episodes,
        teach,
    )
    from empirobot.robot.keys import key_reader
    from empirobot.robot.safety import stopping
    from empirobot.store import ExperienceStore

    if episodes < 0 or teach_n < 0:
        raise EmpirobotError("--episodes and --teach must be >= 0")
    if cell is None and (data / "cell.toml").exists():
        cell = data / "cell.toml"
    config = _load_config(cell)
    sim = make_cell(config, seed=seed) if "sim" in (arm_kind, camera_spec) else None
    arm = _make_arm(arm_kind, config, port=port, cell=sim, baud=baud)
    camera = make_camera(camera_spec, cell=sim, config=config, loop=True)
    real = arm_kind != "sim"
    con = console()
    tty = _is_tty(sys.stdin) and con.is_terminal
    successes = done = 0
    try:
        with stopping(arm), ExperienceStore(data / "experience.sqlite3") as store:
            opener = getattr(arm, "open", None)
            if callable(opener):
                opener()
            robot = LearningRobot(arm, camera, config, store=store, data_dir=data)
            if (data / "models" / "robot.npz").exists():
                robot.load(data)
                con.print(
                    f"continuing from {escape(str(data))}: {len(robot.memory)} memory entries"
                )
            dash = dashboard_session(robot, data, dashboard, dashboard_host, dashboard_port, False)
            with key_reader() as keys, dash:
                show = JogTeacher(robot.arm, keys, con, live=tty) if real else sim.teacher

                def ask(message: str) -> bool:
                    con.print(message)
                    for key in keys:
                        if key == "q":
                            return False
                        if key == "\n":
                            return True
                    return False

                def scenes(stream: int, label: str) -> Any:
                    if not real:
                        return SimScenes(sim, seed, stream=stream)
                    return PersonScenes(ask, label=lambda i: f"{label} {i + 1}")

                if not robot.trained:
                    if real and not teacher:
                        raise EmpirobotError(
                            f"nothing learned yet in {data}: run with --teacher to show "
                            f"{teach_n} scenes first"
                        )
                    if teach_n < 2:
                        raise EmpirobotError("--teach: the nets need at least 2 taught scenes")

                    def taught(what: str, i: int, n: int) -> None:
                        ok = robot.taught[-1].assembled
                        said = "ok" if ok else "the camera test failed"
                        con.print(f"taught scene {i}/{n}: {said}")

                    where = scenes(TAUGHT, "teaching scene")
                    try:
                        teach(robot, show, where, teach_n, progress=taught)
                    except NoMoreScenes:
                        raise EmpirobotError("teaching stopped before the robot learned") from None
                    con.print(f"trained on {teach_n} taught scenes")
                start = store.count("episodes")  # new scenes after a restart
                runs = run_episodes(
                    robot, scenes(AUTONOMOUS, "episode"), episodes, start=start,
                    teacher=show if teacher else None,
                )  # fmt: skip
                for i, result in enumerate(runs):
                    done += 1
                    successes += bool(result.success)
                    con.print(_episode_line(i + 1, result), soft_wrap=True)
            robot.save(data)
            arm.home()
    except TeachingAbandoned as exc:
        raise EmpirobotError(str(exc)) from None
    except RunStopped:  # STOP on the dashboard: the arm was stopped where it was
        con.print(f"{successes}/{done} assemblies succeeded before STOP")
        return
    finally:
        arm.close()
        camera.close()
    con.print(
        f"{successes}/{done} assemblies succeeded; what was learned is in {escape(str(data))}"
    )


GROUP = None
COMMANDS = {"run": arm_command(run_cmd)}
