"""The HTML report and its figures."""

from pathlib import Path

import numpy as np

from empirobot.report.figures import (
    image_png,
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
