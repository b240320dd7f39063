"""What the experiment measured, typed: the one contract between `Experiment` and the
report (report/robot_report.py, report/terminal.py) and the source of summary.json.

Units: joint errors in degrees, tool and assembly errors in mm, rates as shares 0..1,
times in seconds. "Open loop" scores carry one frame's chosen joints out with no camera
feedback; the closed loop is the robot as it really runs (`ClosedLoopScore`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from empirobot.learning.teaching import TaughtExample


@dataclass(frozen=True)
class Scores:
    """One controller on a set of scenes: joint errors (deg) against the exact joints,
    tool errors (mm), grasp and assembly success; ``no_joints`` counts scenes where it gave
    no joints (failures, left out of the errors)."""

    max_err_deg: float
    mean_err_deg: float
    mean_tool_err_mm: float
    max_tool_err_mm: float
    mean_grasp_err_mm: float
    mean_place_err_mm: float
    grasp_success: float
    assembly_success: float
    scenes: int
    no_joints: int


@dataclass(frozen=True)
class ClosedLoopScore:
    """The robot as it runs (camera checks, visual servoing, learning on), judged by the
    cell's truth: share truly assembled, share its camera said so, share they agree, and
    how far A's grasp point came to rest from B's centre (mm, mean)."""

    scenes: int
    assembly_success: float
    camera_says_assembled: float
    camera_agrees: float
    mean_assembly_err_mm: float


@dataclass(frozen=True)
class CalibrationFit:
    """The calibrated baseline's least-squares fit: RMS tool residual (mm) and its time."""

    rms_mm: float
    seconds: float


@dataclass(frozen=True)
class LearnedRow:
    """Table 3, one taught pose: the nets' final joints (deg) and |final - desired| (2, 4),
    grasp then place."""

    grasp_final: np.ndarray
    place_final: np.ndarray
    err: np.ndarray


@dataclass(frozen=True)
class MovedRow:
    """Tables 4-5, one moved pose: the exact grasp joints (deg) and the joint errors (2, 4)."""

    grasp_desired: np.ndarray
    err: np.ndarray


@dataclass(frozen=True)
class CurveEnds:
    """The learning curve's first and last episodes: share corrected, share assembled,
    mean first-choice grasp error (mm)."""

    first_corrected: float
    first_assembled: float
    first_grasp_err_mm: float
    last_corrected: float
    last_assembled: float
    last_grasp_err_mm: float


@dataclass(frozen=True)
class LearningCurve:
    """Per autonomous episode: the robot's verdict (1/0), truly assembled (1/0), the tool
    error of rule 1's choice before any correction (mm, NaN when it made none) and
    whether a phase needed a correction (1/0)."""

    success: np.ndarray
    assembled: np.ndarray
    tool_err_mm: np.ndarray
    corrected: np.ndarray

    def ends(self, n: int = 25) -> CurveEnds | None:
        """`CurveEnds` over the first and last ``n`` episodes (None: no episodes)."""
        if len(self.success) == 0:
            return None
        first, last = slice(0, n), slice(-n, None)
        return CurveEnds(
            first_corrected=float(np.mean(self.corrected[first])),
            first_assembled=float(np.mean(self.assembled[first])),
            first_grasp_err_mm=float(np.nanmean(self.tool_err_mm[first])),
            last_corrected=float(np.mean(self.corrected[last])),
            last_assembled=float(np.mean(self.assembled[last])),
            last_grasp_err_mm=float(np.nanmean(self.tool_err_mm[last])),
        )


def summarize(scores: list[Any]) -> Scores | None:
    """`Scores` of a list of `SceneScore` (None for no scenes)."""
    if not scores:
        return None
    je = np.stack([s.joint_err_deg for s in scores])
    te = np.stack([s.tool_err_mm for s in scores])
    return Scores(
        max_err_deg=float(np.nanmax(je)),
        mean_err_deg=float(np.nanmean(je)),
        mean_tool_err_mm=float(np.nanmean(te)),
        max_tool_err_mm=float(np.nanmax(te)),
        mean_grasp_err_mm=float(np.nanmean(te[:, 0])),
        mean_place_err_mm=float(np.nanmean(te[:, 1])),
        grasp_success=float(np.mean([s.grasped for s in scores])),
        assembly_success=float(np.mean([s.assembled for s in scores])),
        scenes=len(scores),
        no_joints=int(sum(bool(np.all(np.isnan(s.tool_err_mm))) for s in scores)),
    )


#: The open-loop controllers scored on the unseen scenes, in the report's column order.
CONTROLLERS = (
    "paper_nets",
    "unseen_before",
    "unseen_after",
    "geometric_calibrated",
    "geometric_nominal",
    "geometric_true",
)


@dataclass
class ExperimentResults:
    """Everything the experiment's steps measured (each None until its step ran)."""

    taught: list[TaughtExample] = field(default_factory=list)
    train_seconds: float | None = None
    learned: list[LearnedRow] = field(default_factory=list)
    learned_max_err_deg: float | None = None
    moved: list[MovedRow] = field(default_factory=list)
    moved_refused: list[str] = field(default_factory=list)
    moved_scores: Scores | None = None
    paper_nets_moved: Scores | None = None
    unseen_before: Scores | None = None  # the learner as taught
    unseen_after: Scores | None = None  # the learner after the autonomous episodes
    paper_nets: Scores | None = None
    geometric_calibrated: Scores | None = None
    geometric_nominal: Scores | None = None
    geometric_true: Scores | None = None
    identification_accuracy: float | None = None  # on the unseen scenes, before
    identification_after: float | None = None
    unknown_rejected: float | None = None
    unknown_scene_identification: float | None = None
    curve: LearningCurve | None = None
    memory_entries: int | None = None
    closed_loop: ClosedLoopScore | None = None
    calibration: CalibrationFit | None = None
    scenes_refused: dict[str, int] = field(default_factory=dict)
    seconds: float | None = None

    def scores(self, controller: str) -> Scores | None:
        """The open-loop `Scores` of one of CONTROLLERS."""
        if controller not in CONTROLLERS:
            raise KeyError(f"no controller {controller!r}; the controllers are {CONTROLLERS}")
        return getattr(self, controller)

    @property
    def moved_max_err_deg(self) -> float | None:
        """Tables 4-5: the max joint error of the moved poses, deg."""
        return None if self.moved_scores is None else self.moved_scores.max_err_deg

    @property
    def learner_vs_calibrated(self) -> float | None:
        """Mean open-loop tool error, learner after autonomy / calibrated baseline."""
        return _ratio(self.unseen_after, self.geometric_calibrated)

    @property
    def learner_vs_calibrated_before(self) -> float | None:
        """The same ratio for the learner as taught."""
        return _ratio(self.unseen_before, self.geometric_calibrated)

    @property
    def autonomous_success(self) -> float | None:
        """Share of autonomous episodes the robot's camera test passed."""
        return None if self.curve is None else float(np.mean(self.curve.success))

    @property
    def autonomous_assembled(self) -> float | None:
        """Share of autonomous episodes truly assembled."""
        return None if self.curve is None else float(np.mean(self.curve.assembled))

    def value(self, path: str) -> float | None:
        """A number by dotted path ("closed_loop.assembly_success"), None when missing."""
        v: Any = self
        for name in path.split("."):
            v = getattr(v, name, None)
            if v is None:
                return None
        return float(v)

    def summary(self) -> dict[str, Any]:
        """The measured part of summary.json (plain JSON types)."""
        ends = None if self.curve is None else self.curve.ends()
        return {
            **{k: _plain(self.scores(k)) for k in CONTROLLERS if k != "paper_nets"},
            "paper_nets": _plain(self.paper_nets),
            "paper_nets_moved": _plain(self.paper_nets_moved),
            "closed_loop": _plain(self.closed_loop),
            "learned_max_err_deg": self.learned_max_err_deg,
            "moved_max_err_deg": self.moved_max_err_deg,
            "identification_accuracy": self.identification_accuracy,
            "unknown_rejected": self.unknown_rejected,
            "autonomous_success": self.autonomous_success,
            "autonomous_assembled": self.autonomous_assembled,
            "learner_vs_calibrated": self.learner_vs_calibrated,
            "curve_ends": _plain(ends),
            "learner_vs_calibrated_before": self.learner_vs_calibrated_before,
            "memory_entries": self.memory_entries,
            "calibration": _plain(self.calibration),
            "moved_refused": list(self.moved_refused),
            "scenes_refused": dict(self.scenes_refused),
            "seconds": self.seconds,
        }


def _ratio(a: Scores | None, b: Scores | None) -> float | None:
    if a is None or b is None or not a.mean_tool_err_mm or not b.mean_tool_err_mm:
        return None
    return float(a.mean_tool_err_mm / b.mean_tool_err_mm)


def _plain(obj: Any) -> dict[str, Any] | None:
    """A frozen score dataclass as a JSON-ready dict (None stays None)."""
    if obj is None:
        return None
    return {f.name: _number(getattr(obj, f.name)) for f in fields(obj)}


def _number(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


__all__ = [
    "CONTROLLERS",
    "CalibrationFit",
    "ClosedLoopScore",
    "CurveEnds",
    "ExperimentResults",
    "LearnedRow",
    "LearningCurve",
    "MovedRow",
    "Scores",
    "summarize",
]
