"""`empirobot demo`, `learn` and `report`: the learning robot on the simulated cell (its
runs on a real arm are `empirobot run`, in `empirobot.commands.run`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from empirobot.commands._common import SeedOption, console, count_option, finite_option
from empirobot.commands.serve import DashboardOpt, DashHostOpt, DashPortOpt, dashboard_session

DATA_HELP = "The robot's data folder (experience.sqlite3, models/)."
DEFAULT_OUT = Path("empirobot-out")
DEFAULT_DATA = Path("empirobot-data")


#: What the demo's progress steps are, in words (the experiment names them by key).
_STEP_WORDS = {
    "teach": "teaching the poses",
    "train": "training the nets",
    "unseen_before": "unseen scenes, taught",
    "unseen_after": "unseen scenes, learned",
    "autonomous": "autonomous episodes",
    "closed loop": "closed-loop scenes",
}


class _PlainProgress:
    """Progress for a log or a pipe (stderr not a terminal): a plain line when a task
    starts, at each quarter of it and when it ends, never a bar cut to the width."""

    def __init__(self, con) -> None:  # con: rich Console
        self.con = con
        self.shown: dict[str, int] = {}

    def __enter__(self) -> _PlainProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def tick(self, what: str, i: int, n: int, info: str = "") -> None:
        step = i * 4 // max(n, 1)  # a line at each quarter
        if step <= self.shown.get(what, -1):
            return
        self.shown[what] = step
        line = f"{_STEP_WORDS.get(what, what)}: {i}/{n}" + (f"  {info}" if info else "")
        self.con.print(line, soft_wrap=True)


def _progress_bar():  # -> (context manager, callback)
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    con = console(stderr=True)
    if not con.is_terminal:
        plain = _PlainProgress(con)
        return plain, plain.tick
    bar = Progress(
        TextColumn("[bold]{task.description:<22}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        console=con,
    )
    tasks: dict[str, Any] = {}

    def tick(what: str, i: int, n: int, info: str = "") -> None:
        if what not in tasks:
            tasks[what] = bar.add_task(_STEP_WORDS.get(what, what), total=n, info="")
        bar.update(tasks[what], completed=i, info=info)

    return bar, tick


def _stats_table(summary: dict[str, Any]):  # -> rich Table
    from rich.table import Table

    from empirobot.report.robot_report import comparison_table

    t = comparison_table(summary)
    table = Table(title=t.caption, box=None, pad_edge=False, header_style="bold underline")
    heads = []
    for k, h in enumerate(t.header):
        head, _, tail = h.partition(" ")
        if k > 0 and tail and len(h) > 8 and len(head) > 1:  # "paper nets" on two lines:
            h = f"{head}\n{tail}"  # room for more columns in 80
        heads.append(h)
    two = any("\n" in h for h in heads)
    for k, h in enumerate(heads):
        h = f"\n{h}" if two and "\n" not in h else h  # one-line headers sit on the bottom line
        table.add_column(h, justify="left" if k == 0 else "right", no_wrap=True)
    for row in t.rows:
        table.add_row(*[str(c) for c in row])
    return table


def _print_results(exp: Any, summary: dict[str, Any]) -> None:
    """Table 3 (first three and last two poses: the rows the paper published), Tables 4-5,
    the unseen-scene comparison and the targets, each fitting 80 columns."""
    from rich.table import Table

    from empirobot.report.robot_report import joints, signed, table3_rows, target_rows

    con = console()
    r = exp.results
    t3 = Table(  # no rules: two spaces between columns keep the widest row in 75 columns
        title="Table 3: learned poses, joints th1..th4, deg",
        box=None,
        pad_edge=False,
        header_style="bold underline",
    )
    for h in ("pose", "desired", "final", "err", "paper", "diff"):
        t3.add_column(h, justify="right", no_wrap=True)
    rows = table3_rows(r["taught"], r["learned_rows"])
    n = len(r["taught"])
    for row in rows:
        i = row.pose - 1
        if i < 3 or i >= n - 2:
            t3.add_row(
                f"{row.pose} {row.part}" if row.part == "A" else "B",
                joints(row.desired, 1),
                joints(row.final, 1),
                f"{row.err:.3f}",
                "-" if row.paper_err is None else f"{row.paper_err:.1f}",
                signed(row.difference, 1),
            )
        elif i == 3 and row.part == "A":
            t3.add_row("...", "", "", "", "", "")
    con.print(t3)
    con.print("err: max |final - desired|; paper: the paper's on its row of the same number;")
    con.print("diff: empirobot's minus the paper's (report.html has every row)")
    ms = r["moved_summary"]
    con.print(
        f"\nTables 4-5, poses moved {exp.settings.moved_mm:g} mm, A turned up to"
        f" {exp.settings.moved_deg:g} deg (paper: up to 5 deg):"
    )
    con.print(
        f"  max joint error {ms['max_err_deg']:.3f} deg, mean {ms['mean_err_deg']:.3f} deg,"
        f" mean tool error {ms['mean_tool_err_mm']:.3f} mm"
    )
    pm = r.get("paper_nets_moved")
    if pm:
        con.print(
            f"  the paper's nets: max joint error {pm['max_err_deg']:.3f} deg,"
            f" mean tool error {pm['mean_tool_err_mm']:.3f} mm"
        )
    con.print(_stats_table(summary))
    tt = Table(title="Targets", box=None, pad_edge=False, header_style="bold underline")
    for k, h in enumerate(("what", "target", "empirobot", "paper", "met")):
        tt.add_column(h, no_wrap=k > 0)
    for row in target_rows(summary):
        style = "green" if row[-1] == "yes" else "red"
        tt.add_row(*row, style=style)
    con.print(tt)


def _json_ready(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, dict):
        return {k: _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.floating | np.integer):
        return obj.item()
    return obj


def _folder(path: Path, what: str) -> Path:
    """``path`` as a folder, created when missing; a clear error when it is a file."""
    from empirobot.errors import EmpirobotError

    if path.exists() and not path.is_dir():
        raise EmpirobotError(f"{path}: is a file, not a folder; give {what} a folder")
    path.mkdir(parents=True, exist_ok=True)
    return path


def _write_figures(folder: Path, sections: list[Any]) -> None:
    """Each figure of the report also as a PNG file, named after its caption."""
    import re

    from empirobot.modelfile import atomic_write_bytes

    for sec in sections:
        for fig in sec.figures:
            name = re.sub(r"[^a-z0-9]+", "-", fig.caption.lower()).strip("-")[:40] or "figure"
            atomic_write_bytes(folder / f"{name}.png", fig.data())


def _fresh_store(out: Path):  # -> ExperienceStore
    """A new experience database for a demo in ``out``. A database an earlier demo left
    there is replaced; one that holds a robot's own experience is never touched."""
    from empirobot.errors import EmpirobotError
    from empirobot.store import ExperienceStore

    db = out / "experience.sqlite3"
    if db.exists():
        with ExperienceStore(db) as old:
            if old.get_meta("created_by") != "demo":
                raise EmpirobotError(
                    f"{db} holds a robot's experience, not a demo's: give the demo another --out"
                )
    for suffix in ("", "-wal", "-shm"):
        Path(f"{db}{suffix}").unlink(missing_ok=True)
    store = ExperienceStore(db)
    store.set_meta("created_by", "demo")
    return store


ProfileOpt = Annotated[
    str,
    typer.Option(
        "--profile",
        help="The simulated cell: hobby (a real hobby arm's errors, the default) or benign.",
    ),
]
CellOpt = Annotated[
    str | None,
    typer.Option("--cell", help="The cell's engine: simple or mujoco (physics; extra 'mujoco')."),
]
OracleOpt = Annotated[
    bool, typer.Option("--oracle", help="A perfect teacher instead of a person (about 1 mm off).")
]


def _profile_config(profile: str, engine: str | None = None):  # -> CellConfig
    from dataclasses import replace

    from empirobot.config import CellConfig
    from empirobot.errors import EmpirobotError

    if profile not in ("hobby", "benign"):
        raise EmpirobotError(f"--profile must be hobby or benign, got {profile!r}")
    cfg = CellConfig.for_profile(profile)
    return _with_engine(cfg, engine) if engine is not None else replace(cfg)


def _with_engine(cfg: Any, engine: str | None):  # -> CellConfig
    from dataclasses import replace

    from empirobot.errors import EmpirobotError

    if engine is None:
        return cfg
    if engine not in ("simple", "mujoco"):
        raise EmpirobotError(f"--cell must be simple or mujoco, got {engine!r}")
    return replace(cfg, sim=replace(cfg.sim, engine=engine))


def demo(
    seed: SeedOption = 0,
    out: Annotated[Path, typer.Option("--out", help="Folder for the results.")] = DEFAULT_OUT,
    unseen: count_option("--unseen", "Unseen scenes to score", max=100_000) = 500,
    episodes: count_option("--episodes", "Autonomous episodes", min=0, max=100_000) = 300,
    taught: count_option("--taught", "Taught poses", min=4, max=1000) = 19,
    closed: count_option(
        "--closed-loop", "Unseen scenes run as the robot runs", min=0, max=100_000
    ) = 100,
    profile: ProfileOpt = "hobby",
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
    import json
    import time

    from empirobot.learning.experiment import Experiment, ExperimentSettings
    from empirobot.modelfile import atomic_write_text
    from empirobot.report.html import write_report
    from empirobot.report.robot_report import demo_sections
    from empirobot.store import DataFolderLock
    from empirobot.vision.draw import draw_blobs

    t0 = time.perf_counter()
    config = _profile_config(profile, cell)
    _folder(out, "--out")
    settings = ExperimentSettings(
        seed=seed,
        n_unseen=unseen,
        n_autonomous=episodes,
        n_taught=taught,
        n_closed_loop=min(closed, unseen),
        oracle_teacher=oracle,
    )
    con = console()
    who = "the perfect teacher" if oracle else "a person-like teacher"
    engine = "" if config.sim.engine == "simple" else f" on {config.sim.engine}"
    con.print(
        f"[bold]empirobot demo[/bold]: the {profile} cell{engine}, seed {seed}, {who};"
        f" results in {out}/"
    )
    bar, tick = _progress_bar()
    with DataFolderLock(out), _fresh_store(out) as store, bar:
        exp = Experiment(settings, config=config, progress=tick)
        exp.robot.store, exp.robot.data_dir = store, out
        exp.run()
        exp.robot.save(out)
        exp.cell.reset(exp.taught_seeds[0])
        frame = exp.cell.camera.capture()
        percept = exp.robot.perceive(frame)
    summary = exp.summary()
    _print_results(exp, summary)
    frames = {"frame": frame, "fig2": draw_blobs(percept.binary, percept)}
    sections = demo_sections(exp, summary, frames)
    write_report(out / "report.html", "empirobot demo", sections)
    _write_figures(out / "figures", sections)
    atomic_write_text(out / "summary.json", json.dumps(_json_ready(summary), indent=2))
    con.print(
        f"wrote {out / 'report.html'}, {out / 'summary.json'} in {time.perf_counter() - t0:.1f} s"
    )


def _open_robot(
    data: Path, seed: int, profile: str, oracle: bool, engine: str | None = None, **tuned: Any
):
    """The learning robot on a simulated cell over its data folder (models and memory
    loaded when the folder has them); returns (robot, cell, teacher, store). A new folder
    gets a cell.toml of ``profile``; an existing one keeps its own."""
    from empirobot.config import load_cell_config, save_cell_config
    from empirobot.learning.ports import ports
    from empirobot.learning.robot import LearningRobot, RobotSettings
    from empirobot.sim.engines import make_cell
    from empirobot.store import ExperienceStore

    cell_toml = data / "cell.toml"
    config = load_cell_config(cell_toml) if cell_toml.exists() else _profile_config(profile)
    config = _with_engine(config, engine)
    store = ExperienceStore(data / "experience.sqlite3")  # a damaged one is refused here
    if not cell_toml.exists():
        save_cell_config(cell_toml, config)
    cell = make_cell(config, seed, engine=config.sim.engine,
                     teacher_error_mm=0.0 if oracle else None)  # fmt: skip
    arm, camera, teacher = ports(cell)
    settings = RobotSettings.from_config(config.robot, **tuned)
    robot = LearningRobot(arm, camera, config, settings, store=store, data_dir=data)
    if (data / "models" / "robot.npz").exists():
        robot.load(data)
    return robot, cell, teacher, store


def _folder_seed(data: Path, seed: int, con: Any) -> int:
    """The simulated cell's seed of a data folder: the one it was first run with (the
    cell's hidden truth must not change under what the robot learned), else ``seed``."""
    from empirobot.store import ExperienceStore

    db = data / "experience.sqlite3"
    if not db.is_file():
        return seed
    with ExperienceStore(db, readonly=True) as store:
        kept = store.get_meta("cell_seed")
    if kept is None or not kept.isdigit() or int(kept) == seed:
        return seed
    con.print(f"{data} learned on the cell of seed {kept}: continuing on it")
    return int(kept)


def _said(con: Any):  # -> progress callback
    """A teaching progress callback that prints one line per taught scene."""

    def say(what: str, i: int, n: int) -> None:
        con.print(f"taught scene {i}/{n}", highlight=False)

    return say


def learn(
    episodes: count_option("--episodes", "Episodes to run", max=1_000_000) = 100,
    data: Annotated[Path, typer.Option("--data", help=DATA_HELP)] = DEFAULT_DATA,
    teacher: Annotated[
        bool,
        typer.Option(
            "--teacher/--autonomous", help="Let the teacher correct failures (else the robot does)."
        ),
    ] = False,
    seed: SeedOption = 0,
    taught: count_option("--taught", "Poses taught to a new folder", min=4, max=1000) = 19,
    taught_csv: Annotated[
        Path | None,
        typer.Option(
            "--taught-csv",
            help="Teach a new folder from a taught-pose CSV (`empirobot sim teach`): each"
            " row's scene is laid out again and its joints shown.",
        ),
    ] = None,
    profile: ProfileOpt = "hobby",
    oracle: OracleOpt = False,
    cell: CellOpt = None,
    vigilance: finite_option(
        "--vigilance",
        "ART-1 vigilance, 0..1 (default: cell.toml's [robot]).",
        min=0.0,
        max=1.0,
        min_open=True,
    ) = None,
    retrain_every: Annotated[
        int | None,
        typer.Option(
            "--retrain-every",
            min=1,
            max=100_000,
            help="Episodes between retrainings (default: cell.toml's [robot]).",
        ),
    ] = None,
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
    from empirobot.learning.teaching import (
        LEARN,
        ReplayTeacher,
        SimScenes,
        read_taught_csv,
        run_episodes,
        spread_scenes,
        teach,
    )
    from empirobot.store import DataFolderLock

    _folder(data, "--data")
    con = console()
    examples = read_taught_csv(taught_csv) if taught_csv is not None else None
    if examples is not None and not (data / "models" / "robot.npz").exists():
        taught_on = ReplayTeacher(examples).cell_seed()
        if taught_on != seed:
            con.print(f"the cell of seed {taught_on}, where {taught_csv} was taught")
            seed = taught_on
    with DataFolderLock(data) as lock:
        if lock.previous:
            con.print(f"taking over the folder from {lock.previous.describe()}")
        seed = _folder_seed(data, seed, con)
        robot, cell, oracle_or_person, store = _open_robot(
            data, seed, profile, oracle, cell, vigilance=vigilance, retrain_every=retrain_every
        )
        store.set_meta("cell_seed", str(seed))
        with store, dashboard_session(robot, data, dashboard, dashboard_host, dashboard_port):
            if not robot.trained:
                if examples is not None:
                    show = ReplayTeacher(examples)
                    scenes = SimScenes(cell, seed, seeds=show.scene_seeds())
                    con.print(
                        f"a new data folder: teaching the {len(examples)} poses of {taught_csv}"
                    )
                    teach(robot, show, scenes, len(examples), progress=_said(con))
                else:
                    con.print(f"a new data folder: teaching {taught} poses first")
                    scenes = SimScenes(cell, seed, seeds=spread_scenes(cell, seed, taught))
                    teach(robot, oracle_or_person, scenes, taught, progress=_said(con))
            elif examples is not None:
                con.print(f"{data} is taught already: --taught-csv is not used")
            start = store.count("episodes")
            bar, tick = _progress_bar()
            ok, err = 0, []
            shown = oracle_or_person if teacher else None
            with bar:
                runs = run_episodes(
                    robot, SimScenes(cell, seed, stream=LEARN), episodes, start=start, teacher=shown
                )
                for i, res in enumerate(runs):
                    ok += res.success
                    if res.grasp is not None:  # what the camera measured, not the truth
                        err.append(res.grasp.error_before_px / robot.px_per_mm())
                    tick(
                        "episodes",
                        i + 1,
                        episodes,
                        f"success {ok / (i + 1):.1%}  seen grasp error"
                        f" {sum(err) / max(len(err), 1):.2f} mm",
                    )
            robot.retrain(full=True)  # consolidate what the run learned (kept if no worse)
            robot.save(data)
            con.print(
                f"{episodes} episodes, {ok} assemblies ({ok / episodes:.1%});"
                f" {store.count('episodes')} episodes and {len(robot.memory)} outputs in {data}"
            )


def report(
    data: Annotated[Path, typer.Option("--data", help=DATA_HELP)] = DEFAULT_DATA,
    out: Annotated[
        Path | None, typer.Option("--out", help="HTML file (default DATA/experience-report.html).")
    ] = None,
) -> None:
    """Write the HTML report of a robot's data folder.

    Its experience, learning curve, memory of reliabilities and ART-1 templates. The
    folder is only read (it may be read-only, or in use by a running `learn`).
    """
    from empirobot.errors import EmpirobotError
    from empirobot.modelfile import check_output_path
    from empirobot.nets.part_identifier import PartIdentifier
    from empirobot.report.html import write_report
    from empirobot.report.robot_report import data_sections
    from empirobot.store import ExperienceStore

    db = data / "experience.sqlite3"
    if not db.is_file():
        raise EmpirobotError(f"{data}: no experience.sqlite3 here; run `empirobot learn` first")
    target = out or data / "experience-report.html"
    check_output_path(target, suffixes=(".html",), inputs=(db,), option="--out")
    parts = data / "models" / "parts.npz"
    identifier = PartIdentifier.load(parts) if parts.is_file() else None
    with ExperienceStore(db, readonly=True) as store:
        sections = data_sections(store, identifier)
    path = write_report(target, f"empirobot report: {data}", sections)
    console().print(f"wrote {path}")


GROUP = None
COMMANDS = {"demo": demo, "learn": learn, "report": report}
