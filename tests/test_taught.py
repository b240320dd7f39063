"""The one taught-pose CSV (empirobot.taught): round trip, appending, refusals."""

from pathlib import Path

import numpy as np
import pytest

from empirobot.errors import EmpirobotError
from empirobot.learning import teaching
from empirobot.taught import (
    TAUGHT_COLUMNS,
    TaughtExample,
    append_taught_csv,
    check_appendable,
    read_taught_csv,
    write_taught_csv,
)


def _example(i: int, marker: bool = True) -> TaughtExample:
    m = np.array([10.0 + i, 20.0]) if marker else np.full(2, np.nan)
    return TaughtExample(
        f"arm:ssc32:20260101T000000Z:{i}", 100.0 + i, 200.0, -30.5, 300.0, 250.0,
        grasp_q=np.array([80.0, -10.0, -20.0, float(i)]),
        place_q=np.array([70.0, -5.0, -20.0, 0.0]),
        marker_grasp_px=m, marker_place_px=m, a_area=4199.0,
    )  # fmt: skip


def test_one_definition_re_exported_by_the_teaching_layer() -> None:
    assert teaching.TAUGHT_COLUMNS is TAUGHT_COLUMNS
    assert teaching.TaughtExample is TaughtExample
    assert teaching.read_taught_csv is read_taught_csv


def test_an_unseen_marker_round_trips_as_an_empty_cell(tmp_path: Path) -> None:
    path = write_taught_csv(tmp_path / "t.csv", [_example(1, marker=False), _example(2)])
    row = path.read_text().splitlines()[1].split(",")
    assert row[TAUGHT_COLUMNS.index("marker_grasp_u")] == ""  # not "nan": readable again
    a, b = read_taught_csv(path)
    assert not a.saw_grasp_marker and b.saw_grasp_marker
    np.testing.assert_allclose(b.marker_grasp_px, [12.0, 20.0])
    np.testing.assert_allclose(a.grasp_q, [80.0, -10.0, -20.0, 1.0])


def test_append_keeps_the_rows_and_their_column_order(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    assert check_appendable(path) == 0
    append_taught_csv(path, [_example(1)])  # created with its header
    cols = list(reversed(TAUGHT_COLUMNS))  # a file with its columns in another order
    lines = path.read_text().splitlines()
    cells = dict(zip(TAUGHT_COLUMNS, lines[1].split(","), strict=True))
    text = ",".join(cols) + "\n" + ",".join(cells[c] for c in cols)  # no final newline
    path.write_text(text)
    append_taught_csv(path, [_example(2), _example(3)])
    assert path.read_text().startswith(text + "\n")
    back = read_taught_csv(path)
    assert [e.grasp_q[3] for e in back] == [1.0, 2.0, 3.0]
    assert check_appendable(path) == 3


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("kx,ky,th1\n1,2,3\n", "missing columns scene, a_kx"),
        (",".join(TAUGHT_COLUMNS[:14]) + "\n", "missing columns marker_grasp_u"),
        (",".join(TAUGHT_COLUMNS) + "\n" + "s," + "x," * 18 + "1\n", "line 2, a_kx"),
    ],
)
def test_appending_to_another_file_is_refused(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "t.csv"
    path.write_text(text)
    with pytest.raises(EmpirobotError, match=message):
        append_taught_csv(path, [_example(1)])
    assert path.read_text() == text  # nothing changed
