"""The typed results between the experiment and the report (empirobot.learning.results)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from empirobot.learning.results import (
    CONTROLLERS,
    ClosedLoopScore,
    ExperimentResults,
    LearningCurve,
    Scores,
)
from empirobot.report.robot_report import target_rows


def _scores(tool_mm: float, assembled: float = 1.0) -> Scores:
    return Scores(1.0, 0.5, tool_mm, 2 * tool_mm, tool_mm, tool_mm, 1.0, assembled, 10, 0)


def test_ratios_and_paths_come_from_the_typed_scores() -> None:
    r = ExperimentResults(unseen_after=_scores(1.5), geometric_calibrated=_scores(1.0))
    assert r.learner_vs_calibrated == pytest.approx(1.5)
    assert r.learner_vs_calibrated_before is None  # no "before" scores yet
    assert r.value("closed_loop.assembly_success") is None
    r.closed_loop = ClosedLoopScore(20, 0.95, 0.9, 0.95, 1.1)
    assert r.value("closed_loop.assembly_success") == 0.95
    assert r.scores("geometric_calibrated").mean_tool_err_mm == 1.0
    with pytest.raises(KeyError, match="no controller"):
        r.scores("geometric_perfect")


def test_targets_read_the_results_and_judge_them() -> None:
    r = ExperimentResults(unseen_after=_scores(0.7), geometric_calibrated=_scores(1.0))
    r.closed_loop = ClosedLoopScore(20, 0.95, 0.9, 0.95, 1.1)
    rows = {row[0]: row for row in target_rows(r)}
    assert rows["open-loop tool error, learner / calibrated"][2:] == ["0.7", "-", "yes"]
    assert rows["assembled as the robot runs"][2:] == ["0.95", "-", "NO"]  # < 0.99
    assert rows["parts identified"][2] == "-"  # not measured: never "met"
    assert rows["parts identified"][-1] == "NO"


def test_curve_ends_average_the_first_and_last_episodes() -> None:
    n = 60
    curve = LearningCurve(
        success=np.ones(n),
        assembled=np.r_[np.zeros(25), np.ones(35)],
        tool_err_mm=np.r_[np.full(25, 3.0), np.full(10, np.nan), np.full(25, 1.0)],
        corrected=np.r_[np.ones(25), np.zeros(35)],
    )
    ends = curve.ends()
    assert (ends.first_assembled, ends.last_assembled) == (0.0, 1.0)
    assert (ends.first_corrected, ends.last_corrected) == (1.0, 0.0)
    assert (ends.first_grasp_err_mm, ends.last_grasp_err_mm) == (3.0, 1.0)
    assert LearningCurve(*(np.zeros(0),) * 4).ends() is None


def test_summary_is_plain_json_with_every_controller() -> None:
    r = ExperimentResults()
    for name in CONTROLLERS:
        setattr(r, name, _scores(np.float64(1.25)))  # numpy numbers become JSON numbers
    r.curve = LearningCurve(np.ones(3), np.ones(3), np.ones(3), np.zeros(3))
    s = json.loads(json.dumps(r.summary()))
    for name in CONTROLLERS:
        assert s[name]["mean_tool_err_mm"] == 1.25
    assert s["learner_vs_calibrated"] == 1.0
    assert s["autonomous_assembled"] == 1.0
    assert s["curve_ends"]["last_corrected"] == 0.0
