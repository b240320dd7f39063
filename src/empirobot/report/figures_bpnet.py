"""Learning-curve figure of the backprop nets: the paper's Fig. 7 (the BPnet simulator's
error against iterations) in modern form, log loss against epoch; `paper_curve_png` for
the paper's Tables 2-3 experiment, with the paper's own error level."""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from empirobot.nets.table3 import PaperResult


def learning_curve_png(
    curves: Mapping[str, Sequence[float]] | Sequence[float],
    path: str | os.PathLike[str],
    *,
    title: str = "BPnet learning curve",
    ylabel: str = "training MSE (scaled targets)",
    reference: Mapping[str, float] | None = None,
) -> Path:
    """Plot one or more loss curves (loss per epoch, > 0) on a log axis and write a PNG to
    `path` atomically. `curves` maps a label to a curve, or is a single curve;
    `reference` maps labels to horizontal dashed lines (e.g. the paper's error level).
    Returns the path. matplotlib is imported here with the Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from empirobot.modelfile import atomic_write_bytes

    if not isinstance(curves, Mapping):
        curves = {"loss": curves}
    if not curves:
        raise ValueError("no learning curve to plot")
    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=110)
    try:
        for label, curve in curves.items():
            y = np.asarray(curve, dtype=float)
            if y.ndim != 1 or y.size == 0:
                raise ValueError(f"curve {label!r} must be a non-empty 1-D sequence")
            y = np.where(np.isfinite(y) & (y > 0), y, np.nan)
            floor = np.nanmin(y) if np.isfinite(y).any() else 1.0
            y = np.maximum(y, max(floor, 1e-300))
            x = np.arange(1, y.size + 1)
            (line,) = ax.plot(x, y, lw=1.6, label=f"{label} (final {y[-1]:.3g})")
            ax.plot([x[-1]], [y[-1]], "o", color=line.get_color(), ms=4)
        for label, level in (reference or {}).items():
            if np.isfinite(level) and level > 0:
                ax.axhline(level, ls="--", lw=1.2, color="0.35", label=f"{label} ({level:.3g})")
        ax.set_yscale("log")
        ax.set_xlabel("epoch (iteration)")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, which="major", alpha=0.4)
        ax.grid(True, which="minor", alpha=0.12)
        ax.legend(loc="best", fontsize=9)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
    finally:
        plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def paper_curve_png(result: PaperResult, path: str | os.PathLike[str]) -> Path:
    """The learning curve of the paper's experiment (`empirobot.nets.table3`), with the
    level of the paper's Table 3 error in the same units as a dashed line."""
    part, net = result.rows.part, result.net
    return learning_curve_png(
        {f"part {part} ({net.optimizer})": net.loss_curve_},
        path,
        title=f"BPnet learning curve, part {part} (cf. the paper's Fig. 7)",
        reference={"paper's Table 3 error, same units": result.paper_loss},
    )
