"""`empirobot run`: the learning robot's episodes on a real arm (or the simulated one),
with a teacher to show the first scenes and to correct failures. Its options are those of
the other arm commands (`empirobot.commands.hardware`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from empirobot.commands._arm import (
    ArmOpt,
    BaudOpt,
    CameraOpt,
    CellOpt,
    EpisodesOpt,
    PortOpt,
    SimSeedOpt,
    TeachScenesOpt,
    _make_arm,
    arm_command,
)
from empirobot.commands._common import console, option
from empirobot.commands.serve import DashboardOpt, DashHostOpt, DashPortOpt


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
COMMANDS = {"run": arm_command(run_cmd)}
