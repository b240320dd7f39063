"""A data folder's sessions (empirobot.learning.folder): the pieces `learn` and `run` share."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from empirobot.errors import EmpirobotError
from empirobot.learning.folder import (
    EpisodeTally,
    demo_store,
    ensure_folder,
    kept_cell_seed,
    person_scenes,
    teach_first,
)
from empirobot.learning.teaching import NoMoreScenes
from empirobot.store import ExperienceStore


def test_the_tally_counts_successes_and_what_the_camera_saw() -> None:
    tally = EpisodeTally()
    grasp = SimpleNamespace(error_before_px=4.0)
    tally.add(SimpleNamespace(success=True, grasp=grasp), px_per_mm=2.0)
    tally.add(SimpleNamespace(success=False, grasp=None), px_per_mm=2.0)  # no grasp: no error
    assert (tally.done, tally.successes, tally.rate) == (2, 1, 0.5)
    assert tally.seen_grasp_err_mm == [2.0]
    assert tally.line() == "success 50.0%  seen grasp error 2.00 mm"


def test_a_person_lays_out_scenes_until_q() -> None:
    said: list[str] = []
    scenes = person_scenes(iter(["x", "\n", "q"]), said.append, "episode")
    assert scenes.scene(0) == "person:1"  # other keys are ignored until Enter
    with pytest.raises(NoMoreScenes, match="episode 2"):
        scenes.scene(1)
    assert said[0].startswith("episode 1: lay parts A and B apart")
    with pytest.raises(NoMoreScenes):  # the keys ran out: stop, never a hang
        scenes.scene(2)


def test_teaching_needs_two_scenes_and_says_when_it_was_stopped() -> None:
    with pytest.raises(EmpirobotError, match="at least 2"):
        teach_first(SimpleNamespace(), None, None, 1)

    class Stopped:
        def scene(self, i: int) -> str:
            raise NoMoreScenes("stopped before teaching scene 1")

    robot = SimpleNamespace(store=None, taught=[])
    with pytest.raises(EmpirobotError, match="teaching stopped before the robot learned"):
        teach_first(robot, None, Stopped(), 3)


def test_folders_files_and_the_demo_store(tmp_path: Path) -> None:
    f = tmp_path / "a-file"
    f.write_text("x")
    with pytest.raises(EmpirobotError, match="is a file, not a folder; give --data a folder"):
        ensure_folder(f, "--data")
    assert ensure_folder(tmp_path / "new", "--out").is_dir()
    assert kept_cell_seed(tmp_path / "new") is None
    out = tmp_path / "new"
    with demo_store(out) as store:
        store.set_meta("cell_seed", "7")
    assert kept_cell_seed(out) == 7
    with demo_store(out) as store:  # a demo's store is replaced
        assert store.get_meta("cell_seed") is None
    robot_db = tmp_path / "robot"
    robot_db.mkdir()
    with ExperienceStore(robot_db / "experience.sqlite3") as store:
        store.set_meta("cell_seed", "3")
    with pytest.raises(EmpirobotError, match="holds a robot's experience"):
        demo_store(robot_db)
    assert kept_cell_seed(robot_db) == 3  # never touched
