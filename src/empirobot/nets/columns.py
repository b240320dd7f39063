"""Named numeric columns of a CSV file with a header row: the BPnet simulator's data.

`read_csv_columns` reads the columns a net needs (features in pixels and degrees, joint
angles in degrees) as a float array, refusing with one line that names the file, line and
column anything it cannot use; `read_training_data` reads a net's inputs and outputs;
`write_csv` writes rows under a header, atomically.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from empirobot.errors import EmpirobotError
from empirobot.modelfile import atomic_write_text, read_text_input

MAX_CSV_BYTES = 200 * 2**20
MAX_CSV_VALUE = 1e9
"""Larger magnitudes are refused: features are pixels and degrees, and squares of 1e308
overflow."""


def split_names(text: str, what: str) -> list[str]:
    """Column names from a comma-separated option value (``what`` names the option).

    >>> split_names(" kx, ky ,theta_deg,", "--inputs")
    ['kx', 'ky', 'theta_deg']
    """
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise EmpirobotError(f"{what}: give at least one column name, e.g. kx,ky,theta_deg")
    if len(set(names)) != len(names):
        raise EmpirobotError(f"{what}: a column is named twice in {text!r}")
    return names


def _read_rows(path: Path) -> list[list[str]]:
    """The non-blank rows of a CSV file (UTF-8, a BOM allowed), size-checked."""
    text = read_text_input(path, "a CSV file", MAX_CSV_BYTES)
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise EmpirobotError(f"{path}: cannot read it as CSV ({exc})") from None
    return [r for r in rows if any(c.strip() for c in r)]


def _number(path: Path, line: int, name: str, cell: str) -> float:
    """One cell as a finite float within +-MAX_CSV_VALUE."""
    try:
        v = float(cell)
    except ValueError:
        raise EmpirobotError(
            f"{path}: line {line}, column {name!r}: {cell!r} is not a number"
        ) from None
    if not math.isfinite(v):
        raise EmpirobotError(f"{path}: line {line}, column {name!r}: {cell!r} is not finite")
    if abs(v) > MAX_CSV_VALUE:
        raise EmpirobotError(
            f"{path}: line {line}, column {name!r}: {cell!r} is outside +-{MAX_CSV_VALUE:g}"
        )
    return v


def read_csv_columns(path: Path, names: Sequence[str]) -> np.ndarray:
    """The named numeric columns of a CSV file with a header row, as an (n, len(names))
    float array. Raises EmpirobotError naming the file, row and column for a missing file,
    an empty file, a missing column, a short row or a non-numeric or non-finite cell."""
    rows = _read_rows(path)
    if not rows:
        raise EmpirobotError(f"{path}: the file is empty (expected a header row and data)")
    header = [h.strip() for h in rows[0]]
    missing = [n for n in names if n not in header]
    if missing:
        raise EmpirobotError(
            f"{path}: no column {', '.join(repr(m) for m in missing)}; the columns are "
            f"{', '.join(header)}"
        )
    if len(rows) < 2:
        raise EmpirobotError(f"{path}: only a header row, no data")
    idx = [header.index(n) for n in names]
    out = np.empty((len(rows) - 1, len(names)))
    for r, row in enumerate(rows[1:]):
        line = r + 2  # 1-based, the header is line 1
        for c, (j, name) in enumerate(zip(idx, names, strict=True)):
            if j >= len(row):
                raise EmpirobotError(f"{path}: line {line} has no value for column {name!r}")
            out[r, c] = _number(path, line, name, row[j].strip())
    return out


@dataclass(frozen=True)
class TrainingData:
    """Rows to train a net on: X (n, inputs) and Y (n, outputs) in the file's units (pixels,
    degrees), under the column names they were read from."""

    path: Path
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    X: np.ndarray
    Y: np.ndarray

    @property
    def n_rows(self) -> int:
        return self.X.shape[0]


def read_training_data(path: Path, inputs: str, outputs: str) -> TrainingData:
    """The comma-separated `inputs` and `outputs` columns of a CSV file (the ``--inputs``
    and ``--outputs`` options), at least 2 rows; EmpirobotError otherwise."""
    in_names = split_names(inputs, "--inputs")
    out_names = split_names(outputs, "--outputs")
    X = read_csv_columns(path, in_names)
    Y = read_csv_columns(path, out_names)
    if X.shape[0] < 2:
        raise EmpirobotError(f"{path}: {X.shape[0]} data row(s); training needs at least 2")
    return TrainingData(path, tuple(in_names), tuple(out_names), X, Y)


def write_csv(path: Path | None, header: Sequence[str], data: Iterable[Iterable[float]]) -> str:
    """CSV text of `data` under `header` (10 significant digits); written atomically to
    `path` when given.

    >>> print(write_csv(None, ["kx", "th1"], [[26.0, -11.0], [1 / 3, 2e-12]]), end="")
    kx,th1
    26,-11
    0.3333333333,2e-12
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in data:
        w.writerow([f"{v:.10g}" for v in row])
    text = buf.getvalue()
    if path is not None:
        atomic_write_text(path, text)
    return text
