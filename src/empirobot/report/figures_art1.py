"""The learned ART-1 templates as a grid of pictures: the modern form of the paper's Fig. 4
(the ART-1 Simulator's view of what each category stored)."""

from __future__ import annotations

import io
import math
import os
from pathlib import Path

import numpy as np


def templates_figure(
    templates: np.ndarray,
    out: str | os.PathLike[str],
    sizes: np.ndarray | None = None,
    columns: int = 8,
) -> Path:
    """Write a PNG grid of templates (bool (k, M), M a square number of pixels, else one
    row of M) atomically to `out`, each titled with its index and size |T| (`sizes`, or
    counted); dark = 1. Returns the path. matplotlib is imported here (Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from empirobot.modelfile import atomic_write_bytes

    k, M = templates.shape
    side = math.isqrt(M)
    shape = (side, side) if side * side == M else (1, M)
    cols = max(1, min(columns, k))
    rows = max(1, -(-k // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(1.6 * cols, 1.8 * rows), squeeze=False)
    for i, ax in enumerate(axes.flat):
        if i >= k:
            ax.set_axis_off()
            continue
        ax.imshow(
            ~templates[i].reshape(shape), cmap="gray", vmin=0, vmax=1, interpolation="nearest"
        )
        ax.set_xticks([])
        ax.set_yticks([])
        n = int(templates[i].sum()) if sizes is None else int(sizes[i])
        ax.set_title(f"{i}  |T|={n}", fontsize=8)
    fig.suptitle(f"ART-1 templates ({k} categories, dark = 1)", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return atomic_write_bytes(out, buf.getvalue())


def network_templates_png(
    model: str | os.PathLike[str], out: str | os.PathLike[str], columns: int = 8
) -> int:
    """Draw the templates of the ART-1 network saved in `model` (`templates_figure`);
    returns their number. EmpirobotError for a network with no categories."""
    from empirobot.errors import EmpirobotError
    from empirobot.nets.art1 import ART1

    net = ART1.load(model)
    if net.n_categories_ == 0:
        raise EmpirobotError(f"{model}: the network has no categories to show")
    templates_figure(net.templates_, out, net.template_sizes_, columns)
    return net.n_categories_
