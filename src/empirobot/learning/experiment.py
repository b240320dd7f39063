"""The paper's experiment on the simulated cell, end to end, and beyond it.

1. Teach 19 poses of A and B (features from the frames, joints from the teacher): the
   paper's Tables 1-2.
2. Train the two ART-1 networks and the two backprop nets (3x10x10x4, 2x10x10x4).
3. Table 3: the learned poses, desired vs final; Tables 4-5: the same poses moved slightly;
   then unseen random scenes anywhere in the reachable region.
4. The same scenes with the geometric baseline (eq. 10-11), nominal and true calibration.
5. Autonomous episodes (no teacher): the robot tests itself with the camera, corrects its
   failures by visual servoing and retrains; then the unseen scenes again.

Only this evaluation code reads the cell's truth (to score errors and successes); the
robot never does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from empirobot.config import CellConfig
from empirobot.control.calibration import CalibratedController, TaughtPose, calibrate
from empirobot.control.geometric import GeometricController
from empirobot.control.neurovision import NeuroVisionController, features_a, features_b
from empirobot.errors import EmpirobotError
from empirobot.learning.ports import ports
from empirobot.learning.results import (
    CalibrationFit,
    ClosedLoopScore,
    ExperimentResults,
    LearnedRow,
    LearningCurve,
    MovedRow,
    Scores,
    summarize,
)
from empirobot.learning.robot import LearningRobot, RobotSettings
from empirobot.learning.scene import Scene
from empirobot.learning.teaching import (
    AUTONOMOUS,
    TAUGHT,
    UNKNOWN,
    UNSEEN,
    SimScenes,
    TaughtExample,
    scene_seed,
    spread_scenes,
    teach,
)
from empirobot.robot.kinematics import ik
from empirobot.sim.cell import SimCell
from empirobot.sim.parts import PartPose


@dataclass(frozen=True)
class ExperimentSettings:
    """Sizes of the experiment (the paper's 19 taught poses) and its seed."""

    seed: int = 0
    n_taught: int = 19
    n_unseen: int = 500
    n_autonomous: int = 300
    n_unknown: int = 50
    n_closed_loop: int = 100  # unseen scenes run as the robot really runs (camera checks)
    moved_mm: float = 3.0
    moved_deg: float = 3.0
    compare_paper_nets: bool = True
    oracle_teacher: bool = False  # the perfect teacher instead of a person (`--oracle`)
    robot: RobotSettings | None = None  # None: from the cell config's [robot] section


@dataclass
class SceneScore:
    """Open-loop scores of one controller on one scene (degrees, mm)."""

    joint_err_deg: np.ndarray  # (2, 4): grasp and place, |q - q_exact|
    tool_err_mm: np.ndarray  # (2,): grasp, place
    grasped: bool
    assembled: bool


Controller = Callable[[Scene], tuple[np.ndarray, np.ndarray]]


@dataclass
class Experiment:
    """Runs the steps above on one simulated cell; results accumulate in attributes."""

    settings: ExperimentSettings = field(default_factory=ExperimentSettings)
    config: CellConfig = field(default_factory=CellConfig)
    progress: Callable[[str, int, int], None] | None = None
    cell: SimCell = field(init=False)
    robot: LearningRobot = field(init=False)
    results: ExperimentResults = field(default_factory=ExperimentResults, init=False)
    taught_poses: list[dict[str, PartPose]] = field(default_factory=list, init=False)
    taught_seeds: list[int] = field(default_factory=list, init=False)
    paper_nets: NeuroVisionController | None = field(default=None, init=False)
    calibration_poses: list[TaughtPose] = field(default_factory=list, init=False)
    teacher: Any = field(init=False)

    def __post_init__(self) -> None:
        from empirobot.sim.engines import make_cell

        err = 0.0 if self.settings.oracle_teacher else None
        kw = {"teacher_pitch_error_deg": 0.0} if err == 0.0 else {}
        self.cell = make_cell(
            self.config, self.settings.seed, engine=self.config.sim.engine,
            teacher_error_mm=err, **kw,
        )  # fmt: skip
        arm, camera, self.teacher = ports(self.cell)
        self.robot = LearningRobot(arm, camera, self.config, self.settings.robot)

    def _tick(self, what: str, i: int, n: int) -> None:
        if self.progress is not None:
            self.progress(what, i, n)

    # ------------------------------------------------------------------ steps
    def teaching_scenes(self, n: int, candidates: int = 400) -> list[int]:
        """The seeds of ``n`` scenes a careful teacher would choose (`spread_scenes`)."""
        return spread_scenes(self.cell, self.settings.seed, n, candidates)

    def teach(self) -> list[TaughtExample]:
        """Step 1: the taught poses (Tables 1-2 rows: features and desired joints), through
        the one teaching layer (`empirobot.learning.teaching.teach`)."""
        n = self.settings.n_taught
        self.taught_seeds = self.teaching_scenes(n)
        scenes = SimScenes(self.cell, self.settings.seed, seeds=self.taught_seeds)
        taught = teach(self.robot, self.teacher, scenes, n, progress=self._tick, train=False)
        for sd in self.taught_seeds:  # evaluation only: where the parts truly were
            self.cell.reset(sd)
            self.taught_poses.append(self.cell.truth.poses)
        self.results.taught = taught
        self.calibration_poses = [
            TaughtPose(e.a_kx, e.a_ky, e.a_angle_deg, e.b_kx, e.b_ky, e.grasp_q, e.place_q)
            for e in taught
        ]
        return taught

    def train(self) -> None:
        """Step 2: ART-1, the image targets, the task surfaces and both backprop nets; and,
        for comparison, the paper's form of the nets (joint outputs, no shortcut) on the
        same examples."""
        t0 = time.perf_counter()
        self._tick("train", 0, 2)
        self.robot.train()
        self._tick("train", 1, 2)
        if self.settings.compare_paper_nets:
            self.paper_nets = NeuroVisionController(geometry=self.config.arm, paper=True)
            self.paper_nets.fit(*self.robot._taught_arrays())
        self._tick("train", 2, 2)
        self.results.train_seconds = time.perf_counter() - t0

    def score_scene(self, controller: Controller, scene: Scene) -> SceneScore:
        """Open-loop score of one controller's joints on the cell's current scene: joint
        and tool errors against the exact joints, then the grasp and place carried out
        with those joints (no camera feedback) and judged by the physics-lite rules."""
        cell, truth = self.cell, self.cell.truth
        try:
            qa, qb = controller(scene)
        except EmpirobotError:  # the controller found no joints (e.g. out of reach)
            return _failed()
        err_a = self._joint_error(qa, truth.grasp_target_joints)
        tool_a = truth.tool_error_mm(qa, "grasp")
        arm, robot = cell.arm, self.robot
        grasped = assembled = False
        try:
            arm.grip(False)
            robot.move_to(robot.above(qa), arm)
            robot.move_to(qa, arm)
            tool_a = float(np.linalg.norm(truth.tip_now() - truth.grasp_point()))  # as moved
            arm.grip(True)
            grasped = truth.holding
            robot.move_to(robot.above(qa), arm)
        except EmpirobotError:
            pass
        err_b = self._joint_error(qb, truth.place_target_joints)
        tool_b = truth.tool_error_mm(qb, "place")
        if grasped:
            try:
                robot.move_to(robot.above(qb), arm)
                robot.move_to(qb, arm)
                tool_b = truth.tool_error_mm(qb, "place")  # from where the arm came
                arm.grip(False)
                assembled = truth.assembled()
            except EmpirobotError:
                pass
        return SceneScore(np.stack([err_a, err_b]), np.array([tool_a, tool_b]), grasped, assembled)

    @staticmethod
    def _joint_error(q: np.ndarray, exact: Callable[[], np.ndarray]) -> np.ndarray:
        """|q - exact()| per joint; NaN where no exact joints exist (for example a place
        target out of reach because A is held off-centre: its tool error still counts)."""
        try:
            return np.abs(q - exact())
        except EmpirobotError:
            return np.full(4, np.nan)

    def _paper(self, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
        """The paper's nets alone: features straight to joints, no memory, no surface."""
        if self.paper_nets is None:
            raise EmpirobotError("the paper's nets are not trained (compare_paper_nets off)")
        return (
            self.paper_nets.grasp(features_a(scene.a.blob))[0],
            self.paper_nets.place(features_b(scene.b.blob))[0],
        )

    def _learned(self, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
        ca, cb = self.robot.choose(scene)
        return ca.q_deg, cb.q_deg

    def _identified(self, scene: Scene) -> bool:
        """A and B found, each on the blob nearest the true part's projected position."""
        if scene.a is None or scene.b is None:
            return False
        cam, poses = self.cell.truth.camera, self.cell.truth.poses
        for seen, name in ((scene.a, "A"), (scene.b, "B")):
            p = cam.project(np.array([[poses[name].x, poses[name].y, 0.0]]))[0]
            nearest = min(scene.parts, key=lambda s: np.hypot(s.blob.kx - p[0], s.blob.ky - p[1]))
            if nearest is not seen:
                return False
        return True

    def learned_table(self) -> list[LearnedRow]:
        """Step 3a: Table 3, the learned poses: desired vs the nets' final joints."""
        rows = []
        for i, (sd, poses) in enumerate(zip(self.taught_seeds, self.taught_poses, strict=True)):
            self.cell.reset(sd, poses=poses)
            self.cell.camera.capture()  # the taught frame; score on a fresh one
            scene = self.robot.see(self.cell.camera.capture())
            qa, qb = self._learned(scene)
            t = self.results.taught[i]
            err = np.abs(np.stack([qa - t.grasp_q, qb - t.place_q]))
            rows.append(LearnedRow(grasp_final=qa, place_final=qb, err=err))
        self.results.learned = rows
        self.results.learned_max_err_deg = float(np.stack([r.err for r in rows]).max())
        return rows

    def moved_table(self) -> Scores | None:
        """Step 3b: Tables 4-5, the taught poses moved slightly (``moved_mm`` in a seeded
        direction and A turned by up to ``moved_deg``); desired = the exact joints."""
        rng = np.random.default_rng(scene_seed(self.settings.seed, TAUGHT, 10_000))
        s = self.settings
        scores, rows, paper_scores = [], [], []
        refused: list[str] = []
        for sd, poses in zip(self.taught_seeds, self.taught_poses, strict=True):
            moved = {}
            for name, p in poses.items():
                ang = rng.uniform(0, 2 * np.pi)
                dyaw = rng.uniform(-s.moved_deg, s.moved_deg) if name == "A" else 0.0
                moved[name] = PartPose(
                    p.x + s.moved_mm * np.cos(ang), p.y + s.moved_mm * np.sin(ang), p.yaw_deg + dyaw
                )
            try:
                self.cell.reset(sd, poses=moved)
            except EmpirobotError as exc:
                refused.append(str(exc))
                continue
            scene = self.robot.see(self.cell.camera.capture())
            if scene.a is None or scene.b is None:
                refused.append("A or B not identified")
                continue
            exact_a = self.cell.truth.grasp_target_joints()
            sc = self.score_scene(self._learned, scene)
            scores.append(sc)
            rows.append(MovedRow(grasp_desired=exact_a, err=sc.joint_err_deg))
            if self.paper_nets is not None:
                self.cell.reset(sd, poses=moved)
                paper_scores.append(self.score_scene(self._paper, scene))
        r = self.results
        r.moved, r.moved_refused = rows, refused
        r.moved_scores, r.paper_nets_moved = summarize(scores), summarize(paper_scores)
        return r.moved_scores

    def unseen(
        self, key: str, controllers: dict[str, Controller]
    ) -> tuple[dict[str, Scores | None], float]:
        """Steps 3c/4: each controller on the same ``n_unseen`` random scenes; returns the
        `Scores` of each, and the share of scenes with A and B identified."""
        s = self.settings
        scores: dict[str, list[SceneScore]] = {k: [] for k in controllers}
        ident = []
        for i in range(s.n_unseen):
            seed = scene_seed(s.seed, UNSEEN, i)
            self.cell.reset(seed)
            scene = self.robot.see(self.cell.camera.capture())
            ident.append(self._identified(scene))
            for k, (name, ctrl) in enumerate(controllers.items()):
                if k > 0:
                    self.cell.reset(seed)
                if scene.a is None or scene.b is None:
                    scores[name].append(_failed())
                    continue
                scores[name].append(self.score_scene(ctrl, scene))
            self._tick(key, i + 1, s.n_unseen)
        return {name: summarize(scores[name]) for name in controllers}, float(np.mean(ident))

    def unknown_parts(self) -> float:
        """Scenes with the unknown part C beside A and B: C must be rejected."""
        s = self.settings
        rejected, ident = [], []
        for i in range(s.n_unknown):
            self.cell.reset(scene_seed(s.seed, UNKNOWN, i), with_c=True)
            scene = self.robot.see(self.cell.camera.capture())
            cam, poses = self.cell.truth.camera, self.cell.truth.poses
            p = cam.project(np.array([[poses["C"].x, poses["C"].y, 0.0]]))[0]
            nearest = min(
                scene.parts, key=lambda sp: np.hypot(sp.blob.kx - p[0], sp.blob.ky - p[1])
            )
            rejected.append(nearest.name is None)
            ident.append(self._identified(scene))
        self.results.unknown_rejected = float(np.mean(rejected))
        self.results.unknown_scene_identification = float(np.mean(ident))
        return self.results.unknown_rejected

    def autonomous(self) -> LearningCurve:
        """Step 5: autonomous episodes; the learning curve scored on the truth."""
        s = self.settings
        curve: dict[str, list[float]] = {
            "success": [],
            "assembled": [],
            "tool_err_mm": [],
            "corrected": [],
        }
        truth = self.cell.truth
        arm = self.cell.arm
        chosen: dict[str, np.ndarray] = {}
        real_move = arm.move

        def on_choice(scene: Scene, ca, cb) -> None:  # evaluation only
            chosen["A"] = np.asarray(ca.q_deg, dtype=float)

        def move(q, seconds: float = 1.0) -> None:  # evaluation only: the first choice as
            real_move(q, seconds=seconds)  # the arm reached it, before any correction
            qa = chosen.get("A")
            if qa is not None and np.allclose(q, qa):
                curve["tool_err_mm"].append(
                    float(np.linalg.norm(truth.tip_now() - truth.grasp_point()))
                )
                chosen.pop("A")

        arm.move = move  # the robot's port calls the cell's arm by name
        try:
            for i in range(s.n_autonomous):
                self.cell.reset(scene_seed(s.seed, AUTONOMOUS, i))
                chosen.clear()
                res = self.robot.episode(on_choice=on_choice)
                if len(curve["tool_err_mm"]) < len(curve["success"]) + 1:
                    curve["tool_err_mm"].append(float("nan"))
                curve["success"].append(float(res.success))
                curve["assembled"].append(float(truth.assembled()))  # evaluation only
                corrected = any(ph is not None and ph.corrected for ph in (res.grasp, res.place))
                curve["corrected"].append(float(corrected))
                self._tick("autonomous", i + 1, s.n_autonomous)
        finally:
            del arm.move
        self.robot.retrain(full=True)  # consolidate: the nets from scratch on all it learned
        self.results.curve = LearningCurve(**{k: np.array(v) for k, v in curve.items()})
        self.results.memory_entries = len(self.robot.memory)
        return self.results.curve

    def closed_loop(self) -> ClosedLoopScore:
        """The robot as it really runs (camera checks, visual servoing, learning on) on the
        first ``n_closed_loop`` unseen scenes, judged by the truth: the share truly
        assembled, and how far A's grasp point came to rest from B's centre (mm)."""
        s = self.settings
        ok, err, seen_ok = [], [], []
        for i in range(s.n_closed_loop):
            self.cell.reset(scene_seed(s.seed, UNSEEN, i))
            res = self.robot.episode()
            ok.append(self.cell.truth.assembled())
            seen_ok.append(res.success)
            if "A" in self.cell.truth.poses:
                err.append(self.cell.truth.assembly_error_mm())
            self._tick("closed loop", i + 1, s.n_closed_loop)
        nan = float("nan")
        out = ClosedLoopScore(
            scenes=len(ok),
            assembly_success=float(np.mean(ok)) if ok else nan,
            camera_says_assembled=float(np.mean(seen_ok)) if seen_ok else nan,
            camera_agrees=float(np.mean(np.array(ok) == np.array(seen_ok))) if ok else nan,
            mean_assembly_err_mm=float(np.mean(err)) if err else nan,
        )
        self.results.closed_loop = out
        return out

    def controllers(self) -> dict[str, Controller]:
        """The learned robot and the geometric baseline with nominal and true calibration."""
        cfg, truth = self.config, self.cell.truth
        servos = cfg.servo_list()
        nominal = GeometricController(
            self.cell.nominal_camera, cfg.arm, np.zeros(4), cfg.parts, servos=servos
        )
        true = GeometricController(
            truth.camera, cfg.arm, truth.servo_offsets_deg, cfg.parts, servos=servos
        )
        paper = {"paper_nets": self._paper} if self.paper_nets is not None else {}
        cal = calibrate(self.calibration_poses, cfg)
        self.results.calibration = CalibrationFit(rms_mm=cal.rms_mm, seconds=cal.seconds)
        calibrated = CalibratedController(cal, cfg)
        exact = {}
        if cfg.sim.profile == "hobby":  # the limit: the true camera and the whole true arm

            def exact_true(sc: Scene) -> tuple[np.ndarray, np.ndarray]:
                ga = true.grasp_pose(sc.a.blob)[:3, 3]
                pb = true.place_pose(sc.b.blob)[:3, 3]
                return (
                    truth.command_for(ik(ga, -90.0, truth.geometry), ga),
                    truth.command_for(ik(pb, -90.0, truth.geometry), pb, held=True),
                )

            exact = {"geometric_true": exact_true}
        return {
            "learned": self._learned,
            **paper,
            "geometric_calibrated": lambda sc: (
                calibrated.grasp_joints(sc.a.blob),
                calibrated.place_joints(sc.b.blob),
            ),
            "geometric_nominal": lambda sc: (
                nominal.grasp_joints(sc.a.blob),
                nominal.place_joints(sc.b.blob),
            ),
            "geometric_true": exact.get(
                "geometric_true",
                lambda sc: (true.grasp_joints(sc.a.blob), true.place_joints(sc.b.blob)),
            ),
        }

    def run(self) -> ExperimentResults:
        """All steps; returns their results (`summary` gives summary.json's numbers)."""
        t0 = time.perf_counter()
        self.teach()
        self.train()
        self.learned_table()
        self.moved_table()
        r = self.results
        before, r.identification_accuracy = self.unseen("unseen_before", self.controllers())
        r.unseen_before = before.pop("learned")
        for name, scores in before.items():  # paper_nets and the geometric baselines
            setattr(r, name, scores)
        self.unknown_parts()
        self.autonomous()
        after, r.identification_after = self.unseen("unseen_after", {"learned": self._learned})
        r.unseen_after = after["learned"]
        self.closed_loop()
        r.scenes_refused = self.cell.refused_layouts()
        r.seconds = time.perf_counter() - t0
        return r

    def scene_frames(self) -> dict[str, np.ndarray]:
        """The first taught scene as the camera sees it ("frame", BGR) and its binary image
        with each blob's outline, centroid and axis ("fig2", the paper's Fig. 2)."""
        from empirobot.vision.draw import draw_blobs

        self.cell.reset(self.taught_seeds[0])
        frame = self.cell.camera.capture()
        percept = self.robot.perceive(frame)
        return {"frame": frame, "fig2": draw_blobs(percept.binary, percept)}

    def summary(self) -> dict[str, Any]:
        """The numbers of summary.json: the results (`ExperimentResults.summary`), the
        cell's profile, the teacher, the seed and the settings."""
        out = self.results.summary()
        tail = {k: out.pop(k) for k in ("calibration", "moved_refused", "scenes_refused")}
        seconds = out.pop("seconds")
        return {
            **out,
            "profile": self.config.sim.profile,
            "teacher": "oracle" if self.settings.oracle_teacher else "person",
            **tail,
            "seconds": seconds,
            "seed": self.settings.seed,
            "settings": asdict(self.settings),
        }


def _failed() -> SceneScore:
    nan = np.full((2, 4), np.nan)
    return SceneScore(nan, np.array([np.nan, np.nan]), False, False)
