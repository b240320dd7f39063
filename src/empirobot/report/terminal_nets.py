"""What the `bpnet`, `art1` and `identify` commands print, built from their typed results:
rich Tables and plain lines (the commands only print them, lines with markup off).

bpnet: the training header and error table, the paper's Table 3 form. art1: the first
pass of the ART-1 Simulator, the classification of files. identify: each file's summary
line and its blobs' eq. (1)-(6) features.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from rich import box
from rich.table import Table

from empirobot.datasets import JOINT_NAMES
from empirobot.nets.art1 import Explanation
from empirobot.nets.art1_simulator import Presentation, TrainingLog
from empirobot.nets.bpnet import BPNet
from empirobot.nets.bpnet_simulator import FitResult
from empirobot.nets.columns import TrainingData
from empirobot.nets.metrics import JointErrors
from empirobot.nets.table3 import PaperExperiment, PaperResult
from empirobot.report.terminal import progress_bar
from empirobot.vision.files import BlobPattern, FrameFile, Patterns
from empirobot.vision.perceive import Percept

# ----------------------------------------------------------------------------- bpnet


def loss_info(loss: float | None) -> str:
    """The progress bar's text for a training MSE (none before the first epoch).

    >>> loss_info(0.0123), loss_info(None)
    ('loss 1.230e-02', '')
    """
    return "" if loss is None else f"loss {loss:.3e}"


@contextmanager
def loss_bar(description: str, net: BPNet) -> Iterator[Callable[[int, float | None], None]]:
    """A progress bar on stderr over the net's epochs, showing the loss; yields the step
    that `fit_in_steps` calls (epochs done since the last call, the loss)."""
    with progress_bar(description, net.resolved_epochs()) as advance:
        yield lambda n, loss: advance(n, info=loss_info(loss))


def training_header(data: TrainingData, layers: Sequence[int], optimizer: str) -> str:
    return f"{data.path}: {data.n_rows} rows, {'x'.join(map(str, layers))} net, {optimizer}"


def error_table(title: str, names: Sequence[str], e: JointErrors) -> Table:
    """Max and mean |error| per output column."""
    t = Table(title=title, show_lines=False)
    t.add_column("")
    for n in names:
        t.add_column(n, justify="right")
    t.add_row("max |error|", *[f"{v:.4g}" for v in e.per_joint_max])
    t.add_row("mean |error|", *[f"{v:.4g}" for v in e.per_joint_mean])
    return t


def training_summary(r: FitResult) -> str:
    net = r.net
    return (
        f"{net.n_iter_} epochs in {r.seconds:.2f} s ({net.stop_reason_}); final loss "
        f"{net.loss_curve_[-1]:.3e}; {r.errors.summary()}"
    )


def paper_header(x: PaperExperiment) -> str:
    rows = x.rows
    return (
        f"part {x.part}: {'x'.join(map(str, rows.layers))} net on the paper's rows "
        f"{', '.join(map(str, rows.rows))} ({', '.join(rows.feature_names)} -> th1..th4)"
    )


def paper_table(r: PaperResult) -> Table:
    """Table 3's form: per row, the desired angles, the trained net's and the paper's."""
    rows = r.rows
    t = Table(title=f"Table 3 form, part {rows.part}: joint angles (degrees)")
    t.add_column("row", justify="right")
    t.add_column("")
    for name in JOINT_NAMES:
        t.add_column(name, justify="right")
    t.add_column("max |err|", justify="right")
    for i, row in enumerate(rows.rows):
        t.add_row(str(row), "desired", *[f"{v:.1f}" for v in rows.desired[i]], "")
        emp = [f"{v:.4f}".replace("-0.0000", "0.0000") for v in r.predicted[i]]
        t.add_row("", "empirobot", *emp, f"{r.ours.abs_errors[i].max():.1e}")
        t.add_row(
            "",
            "paper",
            *[f"{v:.1f}" for v in rows.final[i]],
            f"{r.theirs.abs_errors[i].max():.2f}",
            end_section=True,
        )
    return t


def paper_report(r: PaperResult) -> list[str | Table]:
    """`paper_table`, the two nets' errors, and for part B the note on its likely
    misprint."""
    lines: list[str | Table] = [
        paper_table(r),
        f"empirobot: {r.ours.summary()}  ({r.net.n_iter_} epochs, {r.seconds:.2f} s)",
        f"paper:     {r.theirs.summary()}",
    ]
    if r.rows.part == "B":
        lines.append(
            "note: B row 2 th3 is printed as 7.5 desired, 17.5 final (a 10 deg entry, "
            "probably a misprint); empirobot trains on the desired 7.5."
        )
    return lines


# ----------------------------------------------------------------------------- art1

_ART1_COLUMNS = ("file", "blob", "category", "similarity", "iterations")


def category_text(category: int, new: bool = False) -> str:
    """The category column: a committed node, a new one, or unknown (-1).

    >>> category_text(3), category_text(3, new=True), category_text(-1)
    ('3', '3 (new)', 'unknown')
    """
    if category >= 0:
        return f"{category} (new)" if new else str(category)
    return "new" if new else "unknown"


def _art1_table(title: str | None = None) -> Table:
    table = Table(box=box.SIMPLE_HEAD, pad_edge=False, title=title)
    for name in _ART1_COLUMNS:
        table.add_column(name, justify="left" if name == "file" else "right", overflow="fold")
    return table


def _blob_text(b: BlobPattern) -> str:
    return f"{b.blob}*" if b.touches_border else str(b.blob)


def first_pass_table(items: Patterns, first: Sequence[Presentation]) -> Table:
    """The ART-1 Simulator's first pass: each input's category and search iterations."""
    table = _art1_table("first pass")
    for b, p in zip(items.blobs, first, strict=True):
        table.add_row(
            str(b.path),
            _blob_text(b),
            category_text(p.category, p.new),
            f"{p.similarity:.3f}" if p.category >= 0 and not p.new else "-",
            str(p.iterations),
        )
    return table


def art1_summary(log: TrainingLog, vigilance: float, L: float, model: Path) -> str:
    state = "stable" if log.stable else f"not stable after {log.passes} passes"
    return (
        f"{log.n_inputs} inputs, {log.n_categories} categories, {log.passes} passes ({state}); "
        f"vigilance {vigilance}, L {L}; wrote {model}"
    )


def classify_table(found: Sequence[tuple[FrameFile, Sequence[Explanation]]]) -> Table:
    """Category, similarity and iterations of each blob of each file (no learning)."""
    table = _art1_table()
    for frame, explanations in found:
        if not frame.percept.blobs:
            table.add_row(str(frame.path), "-", "no blobs", "-", "-")
        for b, e in zip(frame.patterns.blobs, explanations, strict=True):
            table.add_row(
                str(frame.path),
                _blob_text(b),
                category_text(e.category),
                f"{e.similarity:.3f}",
                str(e.iterations),
            )
    return table


# ----------------------------------------------------------------------------- identify


def _fmt(value: float, digits: int = 2) -> str:
    return "undef" if math.isnan(value) else f"{value:.{digits}f}"


def blob_table(percept: Percept) -> Table:
    """Each blob's area, centroid, moments and orientation (eq. 1-6), pixels and degrees."""
    table = Table(box=box.SIMPLE_HEAD, pad_edge=False)
    for name in ("#", "area", "Kx", "Ky", "Ix", "Iy", "Ixy", "theta°", "heading°"):
        table.add_column(name, justify="right", no_wrap=True)
    if any(b.touches_border for b in percept.blobs):
        table.caption = "* touches the image border (the part may be cut off)"
        table.caption_justify = "left"
    for k, b in enumerate(percept.blobs, start=1):
        table.add_row(
            f"{k}*" if b.touches_border else str(k),
            str(b.area),
            _fmt(b.kx),
            _fmt(b.ky),
            _fmt(b.ix, 1),
            _fmt(b.iy, 1),
            _fmt(b.ixy, 1),
            _fmt(b.theta_deg),
            _fmt(b.heading_deg),
        )
    return table


def frame_report(frame: FrameFile, wrote: Path | None = None) -> list[str | Table]:
    """A file's summary line, then its blob table or why it has none, then the picture
    written (`wrote`)."""
    h, w = frame.shape[:2]
    n = len(frame.percept.blobs)
    out: list[str | Table] = [
        f"{frame.path}: {w} x {h} px, threshold {frame.percept.threshold}, {n} blob{'s' * (n != 1)}"
    ]
    out.append(blob_table(frame.percept) if n else f"  no blobs: {frame.no_blobs_reason}")
    if wrote is not None:
        out.append(f"  wrote {wrote}")
    return out
