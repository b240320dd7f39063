"""`empirobot demo`, `learn` and `report`: the learning robot on the simulated cell (its
runs on a real arm are `empirobot run`, in `empirobot.commands.hardware`)."""

from __future__ import annotations

from pathlib import Path

from empirobot.commands._common import (
    Profile,
    SeedOption,
    console,
    count_option,
    finite_option,
    option,
    profile_option,
)
from empirobot.commands.serve import DashboardOpt, DashHostOpt, DashPortOpt

DATA_HELP = "The robot's data folder (experience.sqlite3, models/)."
DEFAULT_OUT = Path("empirobot-out")
DEFAULT_DATA = Path("empirobot-data")


ProfileOpt = profile_option(
    "The simulated cell: hobby (a real hobby arm's errors, the default) or benign."
)
CellOpt = option(
    str | None, "--cell", help="The cell's engine: simple or mujoco (physics; extra 'mujoco')."
)
OracleOpt = option(bool, "--oracle", help="A perfect teacher instead of a person (about 1 mm off).")


def demo(
    seed: SeedOption = 0,
    out: option(Path, "--out", help="Folder for the results.") = DEFAULT_OUT,
    unseen: count_option("--unseen", "Unseen scenes to score", max=100_000) = 500,
    episodes: count_option("--episodes", "Autonomous episodes", min=0, max=100_000) = 300,
    taught: count_option("--taught", "Taught poses", min=4, max=1000) = 19,
    closed: count_option(
        "--closed-loop", "Unseen scenes run as the robot runs", min=0, max=100_000
    ) = 100,
    profile: ProfileOpt = Profile.hobby,
    oracle: OracleOpt = False,
    cell: CellOpt = None,
) -> None:
    """The paper's experiment on the simulated cell, end to end, and beyond it.

    Teaches 19 poses, trains ART-1 and the backprop nets, scores learned, moved and unseen
    poses against the geometric baselines (calibrated from the same taught poses, nominal,
    true), runs autonomous episodes, scores again, runs unseen scenes as the robot really
    runs, and writes OUT/report.html, OUT/summary.json and the robot's data
    (OUT/experience.sqlite3, OUT/models/).
    """
    import time

    from empirobot.config import CellConfig
    from empirobot.learning.experiment import Experiment, ExperimentSettings
    from empirobot.learning.folder import demo_store, ensure_folder
    from empirobot.report.demo_files import write_demo
    from empirobot.report.terminal import demo_header, demo_results, progress_display
    from empirobot.store import DataFolderLock

    t0 = time.perf_counter()
    config = CellConfig.for_profile(profile).with_engine(cell)
    ensure_folder(out, "--out")
    settings = ExperimentSettings(
        seed=seed,
        n_unseen=unseen,
        n_autonomous=episodes,
        n_taught=taught,
        n_closed_loop=min(closed, unseen),
        oracle_teacher=oracle,
    )
    con = console()
    con.print(demo_header(config, settings, out))
    bar, tick = progress_display(console(stderr=True))
    with DataFolderLock(out), demo_store(out) as store, bar:
        exp = Experiment(settings, config=config, progress=tick)
        exp.robot.store, exp.robot.data_dir = store, out
        exp.run()
        exp.robot.save(out)
        frames = exp.scene_frames()
    for renderable in demo_results(exp):
        con.print(renderable)
    report, summary = write_demo(out, exp, frames)
    con.print(f"wrote {report}, {summary} in {time.perf_counter() - t0:.1f} s")


def learn(
    episodes: count_option("--episodes", "Episodes to run", max=1_000_000) = 100,
    data: option(Path, "--data", help=DATA_HELP) = DEFAULT_DATA,
    teacher: option(
        bool,
        "--teacher/--autonomous",
        help="Let the teacher correct failures (else the robot does).",
    ) = False,
    seed: SeedOption = 0,
    taught: count_option("--taught", "Poses taught to a new folder", min=4, max=1000) = 19,
    taught_csv: option(
        Path | None,
        "--taught-csv",
        help="Teach a new folder from a taught-pose CSV (`empirobot sim teach`): each"
        " row's scene is laid out again and its joints shown.",
    ) = None,
    profile: ProfileOpt = Profile.hobby,
    oracle: OracleOpt = False,
    cell: CellOpt = None,
    vigilance: finite_option(
        "--vigilance",
        "ART-1 vigilance, 0..1 (default: cell.toml's [robot]).",
        min=0.0,
        max=1.0,
        min_open=True,
    ) = None,
    retrain_every: option(
        int | None,
        "--retrain-every",
        min=1,
        max=100_000,
        help="Episodes between retrainings (default: cell.toml's [robot]).",
    ) = None,
    dashboard: DashboardOpt = False,
    dashboard_host: DashHostOpt = "127.0.0.1",
    dashboard_port: DashPortOpt = 0,
) -> None:
    """The learning loop on the simulated cell, continuing from the data folder.

    A new folder is first taught (19 poses by a person-like teacher, or the poses of a
    taught-pose CSV). One run at a time per folder; a run killed while teaching leaves
    nothing of its teaching behind, so the next one teaches again, never doubled.
    Progress shows the success rate and the grasp error the camera saw before any
    correction.
    """
    from empirobot.dashboard import attach_if
    from empirobot.learning.folder import MODELS, SimFolder, ensure_folder
    from empirobot.learning.teaching import ReplayTeacher, read_taught_csv
    from empirobot.report.terminal import progress_display
    from empirobot.store import DataFolderLock

    con = console()
    examples = read_taught_csv(taught_csv) if taught_csv is not None else None
    if examples is not None and not (data / MODELS).exists():
        ReplayTeacher(examples).scene_seeds()  # simulated scenes, or refused before any write
        taught_on = ReplayTeacher(examples).cell_seed()
        if taught_on != seed:
            con.print(f"the cell of seed {taught_on}, where {taught_csv} was taught")
            seed = taught_on
    ensure_folder(data, "--data")
    with DataFolderLock(data) as lock:
        if lock.previous:
            con.print(f"taking over the folder from {lock.previous.describe()}")
        tuned = {"vigilance": vigilance, "retrain_every": retrain_every}
        folder = SimFolder.open(data, seed, profile, oracle, cell, **tuned)
        if folder.seed != seed:
            con.print(f"{data} learned on the cell of seed {folder.seed}: continuing on it")
        robot, store = folder.robot, folder.store
        dash = {"data_dir": data, "host": dashboard_host, "port": dashboard_port, "say": con.print}
        with store, attach_if(dashboard, robot, **dash):
            if not robot.trained:
                what = f"the {len(examples)} poses of {taught_csv}" if examples else ""
                con.print(f"a new data folder: teaching {what or f'{taught} poses first'}")

                def said(_what: str, i: int, n: int) -> None:
                    con.print(f"taught scene {i}/{n}")

                folder.teach_new(taught, examples, progress=said)
            elif examples is not None:
                con.print(f"{data} is taught already: --taught-csv is not used")
            bar, tick = progress_display(console(stderr=True))
            tally = None
            with bar:
                for tally in folder.learn(episodes, with_teacher=teacher):
                    tick("episodes", tally.done, episodes, tally.line())
            ok = tally.successes if tally is not None else 0
            con.print(
                f"{episodes} episodes, {ok} assemblies ({ok / episodes:.1%});"
                f" {store.count('episodes')} episodes and {len(robot.memory)} outputs in {data}"
            )


def report(
    data: option(Path, "--data", help=DATA_HELP) = DEFAULT_DATA,
    out: option(
        Path | None, "--out", help="HTML file (default DATA/experience-report.html)."
    ) = None,
) -> None:
    """Write the HTML report of a robot's data folder.

    Its experience, learning curve, memory of reliabilities and ART-1 templates. The
    folder is only read (it may be read-only, or in use by a running `learn`).
    """
    from empirobot.report.demo_files import write_folder_report

    console().print(f"wrote {write_folder_report(data, out)}")


GROUP = None
COMMANDS = {"demo": demo, "learn": learn, "report": report}
