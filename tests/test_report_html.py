"""The HTML report and its figures."""

from pathlib import Path

import numpy as np

from empirobot.report.figures import (
    image_png,
    learning_curve_figure,
    learning_curve_png,
    loss_curves_png,
    moving_average,
    templates_png,
)
from empirobot.report.html import Figure, Section, Table, write_report

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_moving_average() -> None:
    np.testing.assert_allclose(moving_average(np.array([1.0, 3.0, 5.0, 7.0]), 2), [1, 2, 4, 6])
    assert moving_average(np.array([]), 3).size == 0
    np.testing.assert_allclose(moving_average(np.array([1.0, np.nan, 5.0]), 2), [1, 1, 5])


def test_figures_are_pngs() -> None:
    rng = np.random.default_rng(0)
    s = rng.random(60) < 0.8
    pngs = [
        learning_curve_png(s.astype(float), rng.random(60), (~s).astype(float)),
        loss_curves_png({"A": np.geomspace(1, 1e-6, 100)}),
        templates_png({"A": rng.random((3, 6400)) < 0.3, "B": rng.random((1, 6400)) < 0.3}),
        image_png(np.zeros((10, 20, 3), np.uint8)),
        image_png(np.ones((5, 5), bool)),
    ]
    assert all(p.startswith(PNG_MAGIC) for p in pngs)


def test_report_escapes_and_embeds(tmp_path: Path) -> None:
    sec = Section(
        "Results <1>",
        paragraphs=["a & b"],
        tables=[Table(["k", "v"], [["x", 1.5]], caption="T")],
        figures=[Figure(image_png(np.zeros((4, 4), np.uint8)), "zero")],
    )
    path = write_report(tmp_path / "r.html", "Report", [sec])
    text = path.read_text()
    assert "Results &lt;1&gt;" in text and "a &amp; b" in text
    assert "data:image/png;base64," in text and "<td>1.5</td>" in text


def _png_size(png: bytes) -> tuple[int, int]:
    import cv2

    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    return img.shape[1], img.shape[0]


def test_learning_curve_is_page_wide_and_drops_an_empty_tool_error() -> None:
    s = np.ones(40)
    two = learning_curve_png(s, np.linspace(1, 5, 40), np.zeros(40))
    assert _png_size(two)[0] >= 1100  # the full width of the page, not 544 px
    assert len(learning_curve_figure(s, np.linspace(1, 5, 40), np.zeros(40)).axes) == 2
    for no_error in (np.full(40, np.nan), None):  # no empty right-hand panel
        assert len(learning_curve_figure(s, no_error, np.zeros(40)).axes) == 1


def test_indented_cells_keep_their_indent(tmp_path: Path) -> None:
    sec = Section("s", tables=[Table(["k", "v"], [["mean tool, mm", 1], ["  grasp, mm", 2]])])
    text = write_report(tmp_path / "r.html", "R", [sec]).read_text()
    assert "<td>mean tool, mm</td>" in text
    assert "<td style='padding-left: 1.5rem'>grasp, mm</td>" in text


def test_wide_figures_span_the_page(tmp_path: Path) -> None:
    png = image_png(np.zeros((4, 4), np.uint8))
    sec = Section("s", figures=[Figure(png, "wide one", wide=True), Figure(png, "small")])
    text = write_report(tmp_path / "r.html", "R", [sec]).read_text()
    assert text.count("<figure class='wide'>") == 1 and text.count("<figure>") == 1


def test_targets_are_words() -> None:
    from empirobot.learning.results import ExperimentResults
    from empirobot.report.robot_report import TARGETS, target_rows

    rows = target_rows(ExperimentResults())
    assert len(rows) == len(TARGETS)
    for (key, *_), row in zip(TARGETS, rows, strict=True):
        assert row[0] != key and "_" not in row[0], row[0]  # never a summary key


def _taught(n: int):  # n taught poses and their learned rows (final = desired + 0.01)
    from types import SimpleNamespace

    from empirobot.learning.results import LearnedRow

    taught, learned = [], []
    for i in range(n):
        qa, qb = np.full(4, float(i)), np.full(4, -float(i))
        taught.append(SimpleNamespace(grasp_q=qa, place_q=qb))
        fa, fb = qa + 0.01, qb - 0.02
        err = np.abs(np.stack([fa - qa, fb - qb]))
        learned.append(LearnedRow(fa, fb, err))
    return taught, learned


def test_table3_sets_the_paper_beside_empirobot_row_by_row() -> None:
    from empirobot.datasets import paper_rows
    from empirobot.report.robot_report import table3_rows

    taught, learned = _taught(19)
    rows = table3_rows(taught, learned)
    assert [(r.pose, r.part) for r in rows[:4]] == [(1, "A"), (1, "B"), (2, "A"), (2, "B")]
    published = {r.pose for r in rows if r.paper_err is not None}
    assert published == set(paper_rows().A.rows) == {1, 2, 3, 18, 19}
    b2 = next(r for r in rows if (r.pose, r.part) == (2, "B"))
    np.testing.assert_allclose(b2.paper_desired, paper_rows().B.desired[1])
    assert b2.paper_err == 10.0  # 7.5 desired, 17.5 final, as printed
    assert b2.difference is not None and abs(b2.difference - (0.02 - 10.0)) < 1e-9
    a18 = next(r for r in rows if (r.pose, r.part) == (18, "A"))
    np.testing.assert_allclose(a18.paper_final, paper_rows().A.final[3])
    assert all(r.difference is None for r in rows if 3 < r.pose < 18)
    assert len(table3_rows(*_taught(2))) == 4  # fewer poses than the paper: no error


def _memory():
    from empirobot.control.empirical import ReliabilityMemory

    return ReliabilityMemory(scales={"A": np.ones(3), "B": np.ones(2)})


def _store(folder: Path, notes: list[str]):
    from empirobot.control.empirical import ReliabilityMemory
    from empirobot.store import ExperienceStore

    st = ExperienceStore(folder / "experience.sqlite3")
    m = ReliabilityMemory(scales={"A": np.ones(3), "B": np.ones(2)})
    for k, note in enumerate(notes):
        i = m.add("A", np.full(3, float(k)), np.zeros(4), "servo")
        st.record_episode({"mode": "episode", "success": not note, "note": note}, m, [i])
    return st


def test_experience_report_hides_what_is_empty(tmp_path: Path) -> None:
    from empirobot.report.html import render_html
    from empirobot.report.robot_report import data_sections

    (tmp_path / "a").mkdir()
    with _store(tmp_path / "a", ["", ""]) as st:
        text = render_html("r", data_sections(st, None))
    assert "<caption>failures</caption>" not in text
    assert "No failures: every one of the 2 episodes assembled." in text
    assert "no tool-error plot" in text.lower()
    (tmp_path / "b").mkdir()
    with _store(tmp_path / "b", ["", "A is not on B"]) as st:
        text = render_html("r", data_sections(st, None))
    assert "<caption>failures</caption>" in text and "<td>A is not on B</td>" in text
    (tmp_path / "d").mkdir()
    with _store(tmp_path / "d", [""]) as st:
        st.record_episode({"mode": "episode", "success": False, "note": ""}, _memory(), [])
        text = render_html("r", data_sections(st, None))
    assert "1 of the 2 episodes failed; none recorded a reason." in text
    assert "No failures" not in text and "<caption>failures</caption>" not in text
    (tmp_path / "c").mkdir()
    with _store(tmp_path / "c", []) as st:
        text = render_html("r", data_sections(st, None))
    assert "No episodes yet" in text and "Learning curve" not in text


def test_template_notes_say_how_alike_the_templates_are() -> None:
    from empirobot.report.robot_report import template_notes

    t = np.zeros((3, 6400), bool)
    t[:, :100] = True
    t[1, 100:110] = True
    t[2, 100:164] = True
    notes = template_notes({"A": t[:1], "B": t})
    assert notes[0].startswith("Part B's 3 templates differ in 10 to 64 of the 6400 cells")
    assert len(notes) == 2 and template_notes({"A": t[:1]}) == []
    assert template_notes({"A": t[:2]})[0].startswith("Part A's 2 templates differ in 10 of")
