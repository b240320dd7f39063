"""The learning robot on the simulated cell: teach, train, episodes, rules, persistence."""

from dataclasses import replace

import numpy as np
import pytest

from empirobot.control.neurovision import NeuroVisionController
from empirobot.learning.experiment import Experiment, ExperimentSettings
from empirobot.learning.robot import LearningRobot
from empirobot.sim.cell import SimCell
from empirobot.store import ExperienceStore


@pytest.fixture(scope="module")
def trained() -> Experiment:
    """A robot taught 19 poses, with a short delta-rule phase to keep the test quick."""
    settings = ExperimentSettings(
        seed=11, n_unseen=40, n_autonomous=30, n_unknown=10, oracle_teacher=True
    )
    exp = Experiment(settings)
    exp.robot.nets = NeuroVisionController(geometry=exp.config.arm, delta_epochs=2000)
    exp.teach()
    exp.train()
    return exp


def test_learned_poses_are_reproduced(trained: Experiment) -> None:
    trained.learned_table()
    assert trained.results.learned_max_err_deg < 0.1


def test_moved_poses_stay_close(trained: Experiment) -> None:
    trained.moved_table()
    assert trained.results.moved_scores.scenes >= 10
    assert trained.results.moved_max_err_deg < 1.5


def test_parts_identified_and_unknown_rejected(trained: Experiment) -> None:
    trained.unknown_parts()
    assert trained.results.unknown_rejected == 1.0
    assert trained.results.unknown_scene_identification == 1.0


def test_autonomous_episodes_succeed_and_fill_memory(trained: Experiment) -> None:
    trained.autonomous()
    curve = trained.results.curve
    assert curve.success.mean() >= 0.9
    assert len(trained.robot.memory) >= 30
    r = np.array(trained.robot.memory.r)
    assert np.all((r >= 0) & (r <= 1))
    after = trained.unseen("after", {"learned": trained._learned})[0]["learned"]
    assert after.assembly_success >= 0.95
    assert after.mean_tool_err_mm < 1.5


class CheatingRobot(LearningRobot):
    """A robot that reaches for the simulator's hidden world to choose its joints."""

    def choose(self, scene):
        world = self.arm._w  # the SimArm's world: poses, hidden servos
        raise AssertionError(f"the cheat got through: {world.poses}")


class IntrospectingRobot(LearningRobot):
    def choose(self, scene):
        return vars(self.camera)["_w"]


def test_robot_never_reads_the_truth(trained: Experiment) -> None:
    """The robot gets only the Arm, Camera and Teacher ports: reaching through them for the
    hidden world fails, and the same cheat on the bare simulator objects would succeed."""
    exp = trained
    for cls in (CheatingRobot, IntrospectingRobot):
        cheat = cls(exp.robot.arm, exp.robot.camera, exp.config)
        cheat.identifier, cheat.targets = exp.robot.identifier, exp.robot.targets
        cheat.px_per_mm_ = exp.robot.px_per_mm_
        exp.cell.reset(77)
        scene = exp.robot.look()
        with pytest.raises((AttributeError, TypeError)):
            cheat.choose(scene)
    # the broken variant the guard must catch: the bare SimArm lets the cheat through
    bare = CheatingRobot(exp.cell.arm, exp.cell.camera, exp.config)
    with pytest.raises(AssertionError, match="cheat got through"):
        bare.choose(scene)
    for port in (exp.robot.arm, exp.robot.camera, exp.teacher):
        assert not hasattr(port, "__dict__")
        assert not any(isinstance(v, SimCell) for v in vars(type(port)).values())


def test_episodes_are_stored(tmp_path, trained: Experiment) -> None:
    exp = trained
    with ExperienceStore(tmp_path / "e.sqlite3") as store:
        exp.robot.store = store
        try:
            for i in range(3):
                exp.cell.reset(1000 + i)
                exp.robot.episode()
        finally:
            exp.robot.store = None
        assert store.count("episodes") == 3
        rows = store.episodes()
    assert all(r["features_a"] is not None for r in rows)


def test_settings_are_validated() -> None:
    with pytest.raises(ValueError):
        NeuroVisionController(output="pixels")
    s = ExperimentSettings()
    assert replace(s, n_taught=5).n_taught == 5


class FailingServoTeacher:
    """Wraps the cell's teacher and counts how often it is asked."""

    def __init__(self, teacher) -> None:
        self.teacher = teacher
        self.asked = 0

    def grasp_joints(self, part):
        self.asked += 1
        return self.teacher.grasp_joints(part)

    def place_joints(self, part):
        self.asked += 1
        return self.teacher.place_joints(part)


def test_teacher_mode_stores_what_the_teacher_showed(trained: Experiment) -> None:
    exp = trained
    robot = exp.robot
    saved, saved_settings = robot.servo.max_moves, robot.settings
    robot.servo.max_moves = 1  # the robot cannot correct itself: the teacher must
    robot.settings = replace(saved_settings, accept_mm=0.01, servo_tol_mm=0.01)
    teacher = FailingServoTeacher(exp.cell.teacher)
    try:
        n_before = len(robot.memory)
        results = []
        for i in range(6):
            exp.cell.reset(2000 + i)
            results.append(robot.episode(teacher))
    finally:
        robot.servo.max_moves, robot.settings = saved, saved_settings
    assert sum(r.success for r in results) >= 5
    assert teacher.asked >= 6
    new_sources = robot.memory.sources[n_before:]
    assert new_sources.count("teacher") >= 6  # rule 4: what the teacher showed is stored
    assert all(r.grasp.corrected for r in results if r.grasp is not None)


def test_stored_reliability_is_the_one_after_the_update(tmp_path, trained: Experiment) -> None:
    exp = trained
    with ExperienceStore(tmp_path / "e.sqlite3") as store:
        exp.robot.store = store
        try:
            exp.cell.reset(3000)
            res = exp.robot.episode()
        finally:
            exp.robot.store = None
        row = store.episodes()[-1]
    assert res.grasp is not None and res.grasp.entry is not None
    assert row["r_grasp"] == pytest.approx(exp.robot.memory.r[res.grasp.entry])


def test_a_fault_of_the_machine_ends_the_episode_and_teaches_nothing(trained: Experiment) -> None:
    """A serial timeout (any EmpirobotError that is not a refusal) during a move ends the
    run instead of being taken for a failed output (rule 3): the memory is unchanged. A
    refusal (the move was inhibited by the robot's limits) is rule 3 as before."""
    from empirobot.errors import EmpirobotError
    from empirobot.robot.kinematics import JointLimitError

    exp = trained
    robot = exp.robot
    real_move = exp.cell.arm.move
    calls = {"n": 0}

    def failing(kind):
        def move(q, seconds=1.0):
            calls["n"] += 1
            if calls["n"] > 3:  # after the look: during the approach of A
                raise kind("the board did not answer within 2.0 s")
            return real_move(q, seconds=seconds)

        return move

    exp.cell.reset(4321)
    before = (len(robot.memory), list(robot.memory.r))
    exp.cell.arm.move = failing(EmpirobotError)
    try:
        with pytest.raises(EmpirobotError, match="did not answer"):
            robot.episode()
    finally:
        exp.cell.arm.move = real_move
    assert (len(robot.memory), list(robot.memory.r)) == before  # nothing learned from it
    # the broken variant the guard catches: a refusal is the output's fault, rule 3
    calls["n"] = 0
    exp.cell.reset(4321)
    exp.cell.arm.move = failing(JointLimitError)
    try:
        result = robot.episode()
    finally:
        exp.cell.arm.move = real_move
    assert not result.success and "refused" in result.note
