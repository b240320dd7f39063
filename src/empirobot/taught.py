"""The one taught-pose format: `TaughtExample` and its CSV (`TAUGHT_COLUMNS`).

A taught example is one scene: what the camera saw with the arm at home (A's centroid and
angle, net A's inputs; B's centroid, net B's inputs; pixels and degrees in the image
frame; A's area, pixels), the joints a teacher showed for grasping A and for placing it on
B (degrees, commanded), where the gripper's red marker was seen at each of the two poses
(pixels, NaN when not seen) and whether the assembly passed the camera test.

Written by `empirobot sim teach` (the learning robot's teaching) and `empirobot teach` (a
person at a real arm, empirobot.hardware.teach_session); read by `learn --taught-csv`,
`bpnet train` (any columns by name) and `read_taught_csv`. Scene names say where a row was
taught: "sim:<cell seed>:<scene seed>" (a simulated scene that can be laid out again) or
"arm:<arm kind>:<UTC time>:<look>" (a real arm's table, which cannot).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError


@dataclass(frozen=True, eq=False)
class TaughtExample:
    """One taught scene (see the module docstring). ``pattern_a``/``pattern_b``: the parts'
    80 x 80 ART-1 patterns (kept in models/robot.npz, not in the CSV); ``a_area``: A's blob
    area, pixels."""

    scene: str
    a_kx: float
    a_ky: float
    a_angle_deg: float
    b_kx: float
    b_ky: float
    grasp_q: np.ndarray
    place_q: np.ndarray
    marker_grasp_px: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    marker_place_px: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    a_area: float = float("nan")
    assembled: bool = True
    pattern_a: np.ndarray | None = None
    pattern_b: np.ndarray | None = None

    @property
    def xa(self) -> np.ndarray:
        """Net A's features (3,): Kx, Ky, angle."""
        return np.array([self.a_kx, self.a_ky, self.a_angle_deg])

    @property
    def xb(self) -> np.ndarray:
        """Net B's features (2,): Kx, Ky."""
        return np.array([self.b_kx, self.b_ky])

    @property
    def saw_grasp_marker(self) -> bool:
        return bool(np.all(np.isfinite(self.marker_grasp_px)))

    @property
    def saw_place_marker(self) -> bool:
        return bool(np.all(np.isfinite(self.marker_place_px)))


TAUGHT_COLUMNS: tuple[str, ...] = (
    "scene", "a_kx", "a_ky", "a_angle_deg", "b_kx", "b_ky",
    "grasp_th1", "grasp_th2", "grasp_th3", "grasp_th4",
    "place_th1", "place_th2", "place_th3", "place_th4",
    "marker_grasp_u", "marker_grasp_v", "marker_place_u", "marker_place_v",
    "a_area", "assembled",
)  # fmt: skip
REQUIRED = TAUGHT_COLUMNS[:14]  # the marker, area and assembled columns may be left out
MAX_VALUE = 1e6  # no pixel, angle or area of a taught example is larger


def taught_rows(examples: list[TaughtExample]) -> list[dict[str, Any]]:
    """The CSV rows (dicts keyed by TAUGHT_COLUMNS) of ``examples``."""
    rows = []
    for e in examples:
        row: dict[str, Any] = {"scene": e.scene, "a_kx": e.a_kx, "a_ky": e.a_ky}
        row.update(a_angle_deg=e.a_angle_deg, b_kx=e.b_kx, b_ky=e.b_ky)
        for k in range(4):
            row[f"grasp_th{k + 1}"] = float(e.grasp_q[k])
            row[f"place_th{k + 1}"] = float(e.place_q[k])
        row["marker_grasp_u"], row["marker_grasp_v"] = map(float, e.marker_grasp_px)
        row["marker_place_u"], row["marker_place_v"] = map(float, e.marker_place_px)
        row["a_area"] = float(e.a_area)
        row["assembled"] = int(bool(e.assembled))
        rows.append(row)
    return rows


def _cell(v: Any) -> Any:
    """A CSV cell: floats with 4 decimals, NaN (not seen) as an empty cell."""
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.4f}"
    return v


def taught_csv_text(
    examples: list[TaughtExample], *, header: bool = True, columns: tuple[str, ...] = ()
) -> str:
    """The CSV text of ``examples``: the header (unless ``header`` is False) and a row each,
    in the order of ``columns`` (default TAUGHT_COLUMNS)."""
    buf = io.StringIO()
    names = list(columns or TAUGHT_COLUMNS)
    w = csv.DictWriter(buf, fieldnames=names, restval="", lineterminator="\n")
    if header:
        w.writeheader()
    for r in taught_rows(examples):
        w.writerow({k: _cell(v) for k, v in r.items()})
    return buf.getvalue()


def write_taught_csv(path: str | Path, examples: list[TaughtExample]) -> Path:
    """Write ``examples`` as a taught-pose CSV, atomically (replacing the file)."""
    from empirobot.modelfile import atomic_write_text

    return atomic_write_text(Path(path), taught_csv_text(examples))


def _text(path: Path) -> str:
    from empirobot.modelfile import read_text_input

    return read_text_input(path, "a taught-pose CSV")


def _parse(path: Path, text: str, required: tuple[str, ...]) -> tuple[list[str], list[Any]]:
    """(header, examples) of a taught-pose CSV's text; one EmpirobotError names the file,
    the line and the column that is wrong, or the columns that are missing."""
    reader = csv.DictReader(io.StringIO(text))
    header = [h.strip() for h in reader.fieldnames or []]
    missing = [c for c in required if c not in header]
    if missing:
        raise EmpirobotError(
            f"{path}: not a taught-pose CSV (missing columns {', '.join(missing)}; its columns "
            f"are {', '.join(header) or 'none'}; a taught-pose CSV has {', '.join(TAUGHT_COLUMNS)})"
        )
    out = []
    for n, row in enumerate(reader, start=2):

        def num(col: str, optional: bool = False, row=row, n=n) -> float:
            v = (row.get(col) or "").strip()
            if v == "" and optional:
                return float("nan")
            try:
                x = float(v)
            except ValueError:
                raise EmpirobotError(f"{path}: line {n}, {col}: not a number: {v!r}") from None
            if not math.isfinite(x) or abs(x) > MAX_VALUE:
                raise EmpirobotError(f"{path}: line {n}, {col}: {v} is not a finite value")
            return x

        assembled = (row.get("assembled") or "1").strip()
        if assembled not in ("0", "1"):
            raise EmpirobotError(f"{path}: line {n}, assembled: 0 or 1, got {assembled!r}")
        out.append(
            TaughtExample(
                scene=(row.get("scene") or f"row {n - 1}").strip(),
                a_kx=num("a_kx"), a_ky=num("a_ky"), a_angle_deg=num("a_angle_deg"),
                b_kx=num("b_kx"), b_ky=num("b_ky"),
                grasp_q=np.array([num(f"grasp_th{k}") for k in range(1, 5)]),
                place_q=np.array([num(f"place_th{k}") for k in range(1, 5)]),
                marker_grasp_px=np.array([num(f"marker_grasp_{c}", True) for c in "uv"]),
                marker_place_px=np.array([num(f"marker_place_{c}", True) for c in "uv"]),
                a_area=num("a_area", True),
                assembled=assembled == "1",
            )
        )  # fmt: skip
    return header, out


def read_taught_csv(path: str | Path) -> list[TaughtExample]:
    """Read a taught-pose CSV (TAUGHT_COLUMNS, any order; marker and area columns may be
    empty or left out). One EmpirobotError names the file, the row and the column that is
    wrong."""
    path = Path(path)
    _, out = _parse(path, _text(path), REQUIRED)
    if not out:
        raise EmpirobotError(f"{path}: no taught poses in it")
    return out


def check_appendable(path: str | Path) -> int:
    """The number of taught examples in ``path`` (0 when it is missing or empty) after
    checking that examples can be appended to it: every TAUGHT_COLUMNS column in its header
    and every row readable; else one EmpirobotError naming the columns (nothing is
    changed)."""
    path = Path(path)
    if not path.exists():
        return 0
    text = _text(path)
    if not text.strip():
        return 0
    return len(_parse(path, text, TAUGHT_COLUMNS)[1])


def append_taught_csv(path: str | Path, examples: list[TaughtExample]) -> Path:
    """Append ``examples`` to the taught-pose CSV at ``path`` (created with its header when
    missing or empty), in the file's own column order. The file is checked first
    (`check_appendable`) and rewritten atomically, its rows kept as they were: an
    interrupted append leaves the old file, never half a row."""
    from empirobot.modelfile import atomic_write_text

    path = Path(path)
    check_appendable(path)
    text = _text(path) if path.exists() else ""
    if not text.strip():
        return atomic_write_text(path, taught_csv_text(examples))
    header = tuple(h.strip() for h in next(csv.reader(io.StringIO(text))))
    if not text.endswith("\n"):
        text += "\n"
    return atomic_write_text(path, text + taught_csv_text(examples, header=False, columns=header))
