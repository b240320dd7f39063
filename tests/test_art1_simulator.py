"""The ART-1 Simulator's passes as a typed log (nets.art1_simulator), the image files ->
patterns step (vision.files) and what the commands print from them (report.terminal_nets)."""

from __future__ import annotations

import dataclasses
import io
import shutil
from importlib.resources import files
from pathlib import Path

import cv2
import numpy as np
import pytest
from rich.console import Console

from empirobot.errors import EmpirobotError
from empirobot.nets.art1 import ART1
from empirobot.nets.art1_simulator import (
    Presentation,
    TrainingLog,
    classify_patterns,
    first_pass,
    new_art1,
    simulate,
)
from empirobot.report import terminal_nets as show
from empirobot.vision.files import (
    binary_outputs,
    look_at,
    patterns_of,
    read_patterns,
)
from empirobot.vision.perceive import Percept, no_blobs_reason

SAMPLE = Path(str(files("empirobot") / "data" / "sample_frame.png"))


def _text(renderable) -> str:
    con = Console(file=io.StringIO(), width=120, highlight=False)
    con.print(renderable)
    return con.file.getvalue()


def _random_patterns(n: int = 40, m: int = 64, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = rng.random((n, m)) < 0.3
    X[:, 0] = True  # no all-zero row
    return X


@pytest.mark.parametrize("dynamics", ["fast", "full"])
def test_simulate_learns_what_fit_learns(dynamics: str) -> None:
    X = _random_patterns()
    net = new_art1(0.6, 3.0, 19, None, dynamics)
    log = simulate(net, X, max_passes=100)
    ref = ART1(0.6, 3.0, 19, None, dynamics).fit(X, max_epochs=100)  # type: ignore[arg-type]
    np.testing.assert_array_equal(net.templates_, ref.templates_)
    assert (log.passes, log.stable) == (ref.n_epochs_, ref.converged_)
    assert log.passes >= 2 and log.n_categories == ref.n_categories_ > 1
    assert log.n_inputs == len(log.first_pass) == len(X)
    assert isinstance(log, TrainingLog) and all(isinstance(p, Presentation) for p in log.first_pass)
    with pytest.raises(dataclasses.FrozenInstanceError):
        log.passes = 0  # type: ignore[misc]


def test_first_pass_records_each_search_before_it_learns() -> None:
    X = _random_patterns(20)
    net, probe = new_art1(0.6), new_art1(0.6)
    first = first_pass(net, X)
    assert first[0] == Presentation(0, True, 1.0, 1)  # the very first input commits node 0
    for x, p in zip(X, first, strict=True):  # replay on a second net, asking explain first
        e = probe.explain(x) if hasattr(probe, "n_features_in_") else None
        probe.partial_fit(x)
        if e is not None:
            assert (p.similarity, p.iterations) == (e.similarity, e.iterations)
            assert p.new == (e.new_category and p.category >= 0)
        assert p.category == int(probe.labels_[0])
    assert sum(p.new for p in first) == len({p.category for p in first})
    np.testing.assert_array_equal(net.templates_, probe.templates_)


def test_passes_stop_at_the_limit_and_the_first_pass_is_seen_first() -> None:
    X = _random_patterns()
    seen = []
    net = new_art1(0.6)
    log = simulate(net, X, 1, on_first_pass=lambda f: seen.append((len(f), net.n_categories_)))
    assert (log.passes, log.stable) == (1, False)  # the first pass always changes something
    assert seen == [(len(X), log.n_categories)]
    full = new_art1(0.9, 3.0, 0, max_categories=1)
    log = simulate(full, np.array([[1, 1, 0, 0], [0, 0, 1, 1]], bool))
    assert [(p.category, p.new) for p in log.first_pass] == [(0, True), (-1, False)]
    assert "unknown" in _text(show.category_text(-1))


def test_bad_options_and_widths_are_one_clear_error() -> None:
    with pytest.raises(EmpirobotError, match="dynamics must be 'fast' or 'full'"):
        new_art1(dynamics="slow")
    net = new_art1(0.6)
    simulate(net, _random_patterns())
    with pytest.raises(EmpirobotError, match=r"m\.npz: the network takes 64 inputs, the patterns"):
        classify_patterns(net, np.ones((2, 6400), bool), "m.npz")
    assert classify_patterns(net, np.zeros((0, 6400), bool)) == ()
    e = classify_patterns(net, _random_patterns(3))
    assert [x.category for x in e] == net.predict(_random_patterns(3)).tolist()


def test_image_files_to_patterns(tmp_path: Path) -> None:
    frame = read_patterns(SAMPLE)
    assert [b.blob for b in frame.patterns.blobs] == [1, 2] and frame.no_blobs_reason == ""
    X = frame.patterns.X
    assert X.shape == (2, 6400) and X.dtype == bool and X.any(axis=1).all()
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((40, 50, 3), 255, np.uint8))
    both = patterns_of([blank, SAMPLE, SAMPLE])
    assert len(both) == 4 and both.blobs[2].path == SAMPLE and both.blobs[2].blob == 1
    assert read_patterns(blank).patterns.X.shape == (0, 6400)
    with pytest.raises(EmpirobotError, match=f"no parts found in the images \\({blank}: no pixel"):
        patterns_of([blank, blank])
    with pytest.raises(EmpirobotError, match="no such file"):
        patterns_of([tmp_path / "missing.png", SAMPLE])


def test_look_at_and_binary_outputs(tmp_path: Path) -> None:
    out = tmp_path / "fig.png"
    frame = look_at(SAMPLE, threshold="auto", save_binary=out)
    assert out.is_file() and frame.shape == (480, 640, 3) and frame.percept.threshold != 128
    record = frame.record()
    assert record["file"] == str(SAMPLE) and len(record["blobs"]) == 2
    assert binary_outputs(None, [SAMPLE, SAMPLE]) == [None, None]
    copy = tmp_path / "a.png"
    shutil.copy(SAMPLE, copy)
    assert binary_outputs(out, [copy, SAMPLE]) == [
        tmp_path / "fig-a.png",
        tmp_path / "fig-sample_frame.png",
    ]
    with pytest.raises(EmpirobotError, match=r"--save-binary .*is the input"):
        binary_outputs(copy, [copy])
    with pytest.raises(EmpirobotError, match=r"extension '\.gif'"):
        binary_outputs(tmp_path / "f.gif", [SAMPLE])


def test_why_a_frame_has_no_blobs() -> None:
    def percept(share: float) -> Percept:
        binary = np.zeros((10, 100), np.uint8)
        binary.flat[: int(share * 1000)] = 1
        return Percept(90, (), binary)

    assert no_blobs_reason(percept(1.0)).startswith("every pixel is darker than the threshold 90")
    assert "all-bright frame" in no_blobs_reason(percept(1.0), "bright")
    assert no_blobs_reason(percept(0.0), "bright") == (
        "no pixel is at least as bright as the threshold 90"
    )
    assert no_blobs_reason(percept(0.01)) == (
        "only specks darker than the threshold 90 (below --min-area)"
    )


def test_the_printed_tables() -> None:
    frame = read_patterns(SAMPLE)
    net = new_art1(0.8)
    log = simulate(net, frame.patterns.X)
    first = _text(show.first_pass_table(frame.patterns, log.first_pass))
    assert "first pass" in first and "0 (new)" in first and "1 (new)" in first
    assert show.art1_summary(log, 0.8, 3.0, Path("m.npz")) == (
        f"2 inputs, 2 categories, {log.passes} passes (stable); vigilance 0.8, L 3.0; wrote m.npz"
    )
    blank = Percept(128, (), np.zeros((4, 4), np.uint8))
    empty = dataclasses.replace(frame, percept=blank)
    table = _text(
        show.classify_table([(frame, classify_patterns(net, frame.patterns.X)), (empty, ())])
    )
    assert "no blobs" in table and "1.000" in table and table.count(str(SAMPLE.name)) >= 3
    lines = show.frame_report(look_at(SAMPLE), Path("o.png"))
    assert (
        lines[0] == f"{SAMPLE}: 640 x 480 px, threshold 128, 2 blobs"
        and lines[-1] == "  wrote o.png"
    )
    assert "30.01" in _text(lines[1]) and "undef" in _text(lines[1])
