"""A learning robot's data folder (experience.sqlite3, models/, cell.toml) and the sessions
of `empirobot learn` (the simulated cell) and `empirobot run` (any arm) on it: open the
robot on it, teach it when it is new, run episodes with a running tally, save.

One run at a time per folder (the command holds its `DataFolderLock`); teaching is one
store transaction (`teaching.teach`), so a run killed while teaching leaves nothing of it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from empirobot.config import CellConfig, load_cell_config, save_cell_config
from empirobot.errors import EmpirobotError
from empirobot.learning.ports import ports
from empirobot.learning.robot import EpisodeResult, LearningRobot, RobotSettings
from empirobot.learning.teaching import (
    AUTONOMOUS,
    LEARN,
    TAUGHT,
    NoMoreScenes,
    PersonScenes,
    ReplayTeacher,
    SceneSource,
    SimScenes,
    TaughtExample,
    run_episodes,
    spread_scenes,
    teach,
)
from empirobot.store import ExperienceStore

Say = Callable[[str], Any]
MODELS = Path("models") / "robot.npz"


def ensure_folder(path: Path, option: str) -> Path:
    """``path`` as a folder, created when missing; a clear error naming ``option`` when it
    is a file."""
    if path.exists() and not path.is_dir():
        raise EmpirobotError(f"{path}: is a file, not a folder; give {option} a folder")
    path.mkdir(parents=True, exist_ok=True)
    return path


def demo_store(out: Path) -> ExperienceStore:
    """A new experience database for a demo in ``out``. A database an earlier demo left
    there is replaced; one that holds a robot's own experience is never touched."""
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


def open_robot(
    arm: Any,
    camera: Any,
    config: CellConfig,
    data: Path,
    store: ExperienceStore,
    settings: RobotSettings | None = None,
) -> LearningRobot:
    """The learning robot over ``data``: its models and memory loaded when it has them."""
    robot = LearningRobot(arm, camera, config, settings, store=store, data_dir=data)
    if (data / MODELS).exists():
        robot.load(data)
    return robot


def arm_session(
    robot: LearningRobot,
    teacher: Any,
    scenes: Callable[[int, str], SceneSource],
    *,
    teach_n: int,
    episodes: int,
    correct: bool,
    say: Say,
) -> Iterator[EpisodeResult]:
    """`empirobot run`: teach an untrained robot ``teach_n`` scenes first (saying how each
    taught assembly's camera test went), then ``episodes`` episodes on new scenes (after
    those of earlier runs), the teacher correcting failed phases when ``correct``.
    ``scenes(stream, label)`` gives the scene source of a seed stream (TAUGHT, AUTONOMOUS)."""
    if not robot.trained:

        def taught(_what: str, i: int, n: int) -> None:
            ok = robot.taught[-1].assembled
            say(f"taught scene {i}/{n}: {'ok' if ok else 'the camera test failed'}")

        teach_first(robot, teacher, scenes(TAUGHT, "teaching scene"), teach_n, taught)
        say(f"trained on {teach_n} taught scenes")
    start = robot.store.count("episodes") if robot.store is not None else 0
    shown = teacher if correct else None
    where = scenes(AUTONOMOUS, "episode")
    yield from run_episodes(robot, where, episodes, start=start, teacher=shown)


def teach_first(
    robot: LearningRobot,
    teacher: Any,
    scenes: SceneSource,
    n: int,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[TaughtExample]:
    """Teach an untrained robot ``n`` scenes (at least 2, the nets' minimum) and train it;
    a person who stops before the end (`NoMoreScenes`) leaves it untaught."""
    if n < 2:
        raise EmpirobotError("--teach: the nets need at least 2 taught scenes")
    try:
        return teach(robot, teacher, scenes, n, progress=progress)
    except NoMoreScenes:
        raise EmpirobotError("teaching stopped before the robot learned") from None


def person_scenes(keys: Iterator[str], say: Say, label: str) -> PersonScenes:
    """Scenes a person lays out: each is announced with ``say``; Enter on ``keys`` means
    laid out, q (or the keys' end) stop."""

    def ask(message: str) -> bool:
        say(message)
        for key in keys:
            if key == "q":
                return False
            if key == "\n":
                return True
        return False

    return PersonScenes(ask, label=lambda i: f"{label} {i + 1}")


@dataclass
class EpisodeTally:
    """A session's episodes so far: how many, how many assembled (the robot's camera test)
    and the grasp errors the camera saw before any correction (mm)."""

    done: int = 0
    successes: int = 0
    seen_grasp_err_mm: list[float] = field(default_factory=list)

    def add(self, result: EpisodeResult, px_per_mm: float) -> None:
        self.done += 1
        self.successes += bool(result.success)
        if result.grasp is not None:  # what the camera measured, not the truth
            self.seen_grasp_err_mm.append(result.grasp.error_before_px / px_per_mm)

    @property
    def rate(self) -> float:
        return self.successes / max(self.done, 1)

    def line(self) -> str:
        """ "success 93.0%  seen grasp error 1.21 mm" """
        errs = self.seen_grasp_err_mm
        return f"success {self.rate:.1%}  seen grasp error {sum(errs) / max(len(errs), 1):.2f} mm"


def kept_cell_seed(data: Path) -> int | None:
    """The simulated cell's seed a folder first learned on (its hidden truth must not change
    under what the robot learned), None for a new folder."""
    db = data / "experience.sqlite3"
    if not db.is_file():
        return None
    with ExperienceStore(db, readonly=True) as store:
        kept = store.get_meta("cell_seed")
    return int(kept) if kept is not None and kept.isdigit() else None


@dataclass
class SimFolder:
    """The learning robot on a simulated cell over its data folder (`empirobot learn`)."""

    data: Path
    seed: int
    robot: LearningRobot
    cell: Any
    teacher: Any  # the cell's person-like (or perfect) teacher
    store: ExperienceStore

    @classmethod
    def open(
        cls,
        data: Path,
        seed: int,
        profile: str = "hobby",
        oracle: bool = False,
        engine: str | None = None,
        **tuned: Any,
    ) -> SimFolder:
        """Open ``data`` on the cell of ``seed`` (or of the seed it first learned on). A new
        folder gets a cell.toml of ``profile``; an existing one keeps its own. ``tuned``:
        RobotSettings overrides (vigilance, retrain_every; None keeps cell.toml's)."""
        from empirobot.sim.engines import make_cell

        kept = kept_cell_seed(data)
        seed = seed if kept is None else kept
        cell_toml = data / "cell.toml"
        config = load_cell_config(cell_toml) if cell_toml.exists() else None
        config = (config or CellConfig.for_profile(profile)).with_engine(engine)
        store = ExperienceStore(data / "experience.sqlite3")  # a damaged one is refused here
        if not cell_toml.exists():
            save_cell_config(cell_toml, config)
        store.set_meta("cell_seed", str(seed))
        err = 0.0 if oracle else None
        cell = make_cell(config, seed, engine=config.sim.engine, teacher_error_mm=err)
        arm, camera, teacher = ports(cell)
        settings = RobotSettings.from_config(config.robot, **tuned)
        robot = open_robot(arm, camera, config, data, store, settings)
        return cls(data, seed, robot, cell, teacher, store)

    def teach_new(
        self,
        n: int,
        examples: list[TaughtExample] | None = None,
        progress: Callable[[str, int, int], None] | None = None,
    ) -> list[TaughtExample]:
        """Teach the new folder: ``n`` scenes spread over the work space by its teacher, or
        the scenes of taught ``examples`` laid out again with their joints shown."""
        if examples is not None:
            show = ReplayTeacher(examples)
            scenes = SimScenes(self.cell, self.seed, seeds=show.scene_seeds())
            return teach(self.robot, show, scenes, len(examples), progress=progress)
        scenes = SimScenes(self.cell, self.seed, seeds=spread_scenes(self.cell, self.seed, n))
        return teach(self.robot, self.teacher, scenes, n, progress=progress)

    def learn(self, n: int, with_teacher: bool = False) -> Iterator[EpisodeTally]:
        """``n`` episodes on new scenes (after those of earlier runs), the teacher correcting
        failures when ``with_teacher``; yields the tally after each. Then the nets are
        refitted on all the robot learned (kept only when no worse) and saved."""
        start = self.store.count("episodes")
        tally = EpisodeTally()
        scenes = SimScenes(self.cell, self.seed, stream=LEARN)
        shown = self.teacher if with_teacher else None
        for result in run_episodes(self.robot, scenes, n, start=start, teacher=shown):
            tally.add(result, self.robot.px_per_mm())
            yield tally
        self.robot.retrain(full=True)  # consolidate what the run learned
        self.robot.save(self.data)


def teach_on_sim(
    config: CellConfig, seed: int, n: int, oracle: bool = False
) -> list[TaughtExample]:
    """``n`` examples taught on the simulated cell of ``seed`` by its person-like teacher
    (``oracle``: the perfect one), on scenes spread over the work space, each with the
    robot's camera test of the taught assembly (`empirobot sim teach`); nothing trained."""
    from empirobot.sim.cell import SimCell

    cell = SimCell(config, seed=seed, teacher_error_mm=0.0 if oracle else None)
    arm, camera, teacher = ports(cell)
    robot = LearningRobot(arm, camera, config)
    scenes = SimScenes(cell, seed, seeds=spread_scenes(cell, seed, n, max(400, 2 * n)))
    return teach(robot, teacher, scenes, n, train=False)
