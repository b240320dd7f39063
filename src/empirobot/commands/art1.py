"""`empirobot art1 ...`: the paper's ART-1 Simulator (section 3) on image files: train a
network on the blobs' patterns, classify them, show its templates (Fig. 4)."""

from __future__ import annotations

from pathlib import Path

from empirobot.commands._common import (
    ThresholdOption,
    argument,
    console,
    count_option,
    finite_option,
    option,
)

GROUP = "art1"
GROUP_HELP = "The ART-1 simulator: train on images, classify, show the templates."

MAX_NODES = 1000
"""Upper bound on --initial and --max-categories (each F2 node keeps 2 x 6400 weights)."""
MAX_EPOCHS = 10_000
_OUT_HELP = " Its folder must exist (a missing last folder is created); never an input."


def train(
    images: argument(list[Path], help="Image files with the parts to learn."),
    model: option(Path, "--model", help="Where to save the network (.npz)." + _OUT_HELP),
    vigilance: finite_option(
        "--vigilance",
        "Vigilance rho in (0, 1] (paper: 1.0).",
        min=0.0,
        max=1.0,
        min_open=True,
        short="-r",
    ) = 1.0,
    L: finite_option("--L", "L > 1 of eq. (9).", min=1.0, max=1e6, min_open=True) = 3.0,
    initial: count_option(
        "--initial", "Uncommitted F2 nodes at the start (paper: 19)", max=MAX_NODES
    ) = 19,
    max_categories: option(
        int | None,
        "--max-categories",
        min=1,
        max=MAX_NODES,
        help=f"Cap on the categories, 1..{MAX_NODES}.",
    ) = None,
    dynamics: option(str, "--dynamics", help="fast (eq. 7-9) or full (F1 equations).") = "fast",
    epochs: count_option("--epochs", "At most this many passes", max=MAX_EPOCHS) = 100,
    threshold: ThresholdOption = 128,
) -> None:
    """Learn the parts in IMAGES; prints each input's category and search iterations."""
    from empirobot.modelfile import check_output_path
    from empirobot.nets.art1_simulator import new_art1, simulate
    from empirobot.report.terminal_nets import art1_summary, first_pass_table
    from empirobot.vision.files import patterns_of

    check_output_path(model, suffixes=(".npz",), inputs=tuple(images), option="--model")
    net = new_art1(vigilance, L, initial, max_categories, dynamics)
    items = patterns_of(images, threshold)
    log = simulate(net, items.X, epochs, lambda p: console().print(first_pass_table(items, p)))
    net.save(model)
    console().print(art1_summary(log, vigilance, L, model))


def classify(
    images: argument(list[Path], help="Image files to classify."),
    model: option(Path, "--model", help="A network saved by `art1 train`."),
    threshold: ThresholdOption = 128,
) -> None:
    """Category, similarity and search iterations of every blob (no learning)."""
    from empirobot.nets.art1 import ART1
    from empirobot.nets.art1_simulator import classify_patterns
    from empirobot.report.terminal import FileErrors
    from empirobot.report.terminal_nets import classify_table
    from empirobot.vision.files import read_patterns

    net = ART1.load(model)
    files = FileErrors(len(images))
    frames = files.each(read_patterns, images, threshold)
    found = [(f, classify_patterns(net, f.patterns.X, model)) for f in frames]
    console().print(classify_table(found))
    files.finish()


def show(
    model: option(Path, "--model", help="A network saved by `art1 train`."),
    out: option(Path, "--out", help="PNG file to write (.png)." + _OUT_HELP) = Path(
        "templates.png"
    ),
    columns: count_option("--columns", "Templates per row", max=100) = 8,
) -> None:
    """Draw the learned templates as a grid (the paper's Fig. 4)."""
    from empirobot.modelfile import check_output_path
    from empirobot.report.figures_art1 import network_templates_png

    check_output_path(out, suffixes=(".png",), inputs=(model,), option="--out")
    n = network_templates_png(model, out, columns)
    console().print(f"{n} templates -> {out}")


COMMANDS = {"train": train, "classify": classify, "show": show}
