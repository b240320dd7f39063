"""What `empirobot demo` prints: at 80 columns no cell of Table 3 or of the comparison wraps
or is cut, and piped progress is plain lines, never a bar cut to the width."""

from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np
from rich.console import Console

from empirobot.learning.results import (
    CONTROLLERS,
    ClosedLoopScore,
    ExperimentResults,
    LearnedRow,
    Scores,
)
from empirobot.report.terminal import demo_results, progress_display


def _exp(n: int = 19) -> SimpleNamespace:
    rng = np.random.default_rng(0)
    taught, learned = [], []
    for _ in range(n):
        qa = rng.uniform(-49.99, 79.99, 4)  # the widest joints a pose has: -49.9 .. 79.9
        qb = rng.uniform(-49.99, 79.99, 4)
        qa[0] = qb[2] = -49.99
        taught.append(SimpleNamespace(grasp_q=qa, place_q=qb))
        fa, fb = qa + 0.004, qb - 0.002
        learned.append(LearnedRow(fa, fb, np.abs(np.stack([fa - qa, fb - qb]))))
    stats = Scores(
        max_err_deg=13.24,
        mean_err_deg=2.156,
        mean_tool_err_mm=113.441,
        max_tool_err_mm=130.55,
        mean_grasp_err_mm=110.4,
        mean_place_err_mm=116.5,
        grasp_success=0.95,
        assembly_success=0.4,
        scenes=500,
        no_joints=0,
    )
    results = ExperimentResults(taught=taught, learned=learned, learned_max_err_deg=0.01065)
    for name in CONTROLLERS:
        setattr(results, name, stats)
    results.moved_scores = results.paper_nets_moved = stats
    results.closed_loop = ClosedLoopScore(100, 0.95, 0.96, 0.99, 1.2)
    results.identification_accuracy = results.unknown_rejected = 1.0
    results.seconds = 88.1
    settings = SimpleNamespace(moved_mm=3.0, moved_deg=3.0)
    return SimpleNamespace(results=results, settings=settings)


def _printed(width: int) -> str:
    out = io.StringIO()
    con = Console(file=out, width=width, highlight=False, color_system=None)
    for renderable in demo_results(_exp()):
        con.print(renderable)
    return out.getvalue()


def test_tables_fit_80_columns() -> None:
    text = _printed(80)
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= 80
    assert "…" not in text  # no cell cut short
    t3 = lines[lines.index(next(x for x in lines if "Table 3" in x)) :]
    rows = [x for x in t3 if x.strip().startswith(("1 A", "B", "2 A", "3 A", "18 A", "19 A"))]
    assert len(rows) == 10, "each of the 5 poses shown is one A line and one B line"
    assert sum("-49.99" in x or "-50.0" in x for x in rows) == 10  # both joints, one line
    for words in ("open loop", "assembled", "learned poses, max joint error"):
        assert words in text
    assert "unseen_after" not in text and "assembly_success" not in text
    head = next(x for x in lines if x.startswith("open loop"))
    assert "calibrated" in head and "true" in head  # one-line headers on the bottom line


def test_the_guard_sees_a_wrapped_cell() -> None:
    """The same output at 60 columns is cut: the test above would catch it."""
    text = _printed(60)
    assert "…" in text or max(len(x) for x in text.splitlines()) > 60


def test_piped_progress_is_plain_lines() -> None:
    out = io.StringIO()
    con = Console(file=out, width=80, highlight=False)  # a file: not a terminal
    bar, tick = progress_display(con)
    with bar:
        for i in range(1, 101):
            tick("unseen_after", i, 100, "success 99.0%")
        tick("train", 2, 2)
    lines = out.getvalue().splitlines()
    assert lines[0] == "unseen scenes, learned: 1/100  success 99.0%"
    assert lines[-2] == "unseen scenes, learned: 100/100  success 99.0%"
    assert lines[-1] == "training the nets: 2/2"
    assert len(lines) == 6  # a line at each quarter, not one per tick
    assert not any("..." in x or "…" in x for x in lines)
