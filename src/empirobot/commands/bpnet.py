"""`empirobot bpnet ...`: the paper's BPnet simulator (train on a CSV, predict, the paper's
Tables 2-3 experiment), with a progress bar and the learning-curve figure (Fig. 7)."""

from __future__ import annotations

from pathlib import Path

import typer

from empirobot.commands._common import argument, console, finite_option, option, seed_option

GROUP = "bpnet"
GROUP_HELP = "The BPnet simulator: backprop nets from image features to joint angles."

MAX_EPOCHS = 1_000_000

_OPTIMIZER_HELP = "delta (generalised delta rule with momentum) or lm (Levenberg-Marquardt)"
_OUT_HELP = " Its folder must exist (a missing last folder is created); never an input."
LrOpt = finite_option("--lr", "Learning rate (delta), > 0.", min=0.0, min_open=True)
MomentumOpt = finite_option("--momentum", "Momentum (delta), 0 <= m < 1.", min=0.0, max=1.0)
SeedOpt = seed_option("Random seed for the initial weights, >= 0.")
ModelOutOpt = option(Path | None, "--model", help="Save the trained net here (.npz)." + _OUT_HELP)
PlotOpt = option(Path | None, "--plot", help="Write the learning curve here (.png)." + _OUT_HELP)


def train(
    data: argument(Path, help="CSV file with a header row."),
    inputs: option(str, help="Input column names, comma-separated.") = "kx,ky,theta_deg",
    outputs: option(str, help="Output column names.") = "th1,th2,th3,th4",
    layers: option(str, help="Layer sizes, e.g. 3,10,10,4 (default: inputs,10,10,outputs).") = "",
    epochs: option(
        int | None,
        min=1,
        max=MAX_EPOCHS,
        help=f"Epochs (delta, default 20000) or iterations (lm, 100), 1..{MAX_EPOCHS:,}.",
    ) = None,
    optimizer: option(str, help=_OPTIMIZER_HELP) = "delta",
    activation: option(str, help="Hidden units: sigmoid, tanh, relu, linear.") = ("sigmoid"),
    lr: LrOpt = 0.2,
    momentum: MomentumOpt = 0.9,
    batch: option(str, help="full, online or a mini-batch size (delta).") = "full",
    alpha: finite_option("--alpha", "L2 penalty on the weights, >= 0.", min=0.0) = 0.0,
    seed: SeedOpt = 0,
    model: ModelOutOpt = None,
    plot: PlotOpt = None,
) -> None:
    """Train a net on DATA.csv and report its error on the training rows."""
    from empirobot.modelfile import check_output_path
    from empirobot.nets import bpnet_simulator as sim
    from empirobot.nets.columns import read_training_data
    from empirobot.report import terminal_nets as show
    from empirobot.report.figures_bpnet import learning_curve_png

    if model is not None:
        check_output_path(model, suffixes=(".npz",), inputs=(data,), option="--model")
    if plot is not None:
        check_output_path(plot, suffixes=(".png",), inputs=(data, model), option="--plot")
    rows = read_training_data(data, inputs, outputs)
    sizes = sim.parse_layers(layers, len(rows.input_names), len(rows.output_names))
    net = sim.make_net(sizes, optimizer, epochs, lr, momentum, batch, seed, alpha, activation)
    sim.check_size(net, rows.n_rows)
    con = console()
    con.print(show.training_header(rows, sizes, optimizer))
    with show.loss_bar("training", net) as step:
        result = sim.fit_and_score(net, rows, step)
    con.print(show.error_table("error on the training rows", rows.output_names, result.errors))
    con.print(show.training_summary(result))
    if model is not None:
        con.print(f"model: {net.save(model)}")
    if plot is not None:
        con.print(f"learning curve: {learning_curve_png({data.name: net.loss_curve_}, plot)}")


def predict(
    data: argument(Path, help="CSV file with the model's input columns."),
    model: option(Path, "--model", help="A model saved by `bpnet train`."),
    out: option(
        Path | None, "--out", help="Write the predictions here (.csv; default: stdout)." + _OUT_HELP
    ) = None,
) -> None:
    """Predict the outputs for each row of DATA.csv (CSV on stdout or --out).

    When the file also has the model's output columns, the error is reported on stderr.
    """
    from empirobot.modelfile import check_output_path
    from empirobot.nets.bpnet_simulator import predict_csv
    from empirobot.nets.columns import write_csv

    if out is not None:
        check_output_path(out, suffixes=(".csv",), inputs=(data, model), option="--out")
    p = predict_csv(model, data)
    text = write_csv(out, p.header, p.rows)
    err = console(stderr=True)
    if out is None:
        typer.echo(text, nl=False)
    else:
        err.print(f"{len(p.P)} predictions: {out}")
    if p.errors is not None:
        err.print(f"against the file's {', '.join(p.output_names)}: {p.errors.summary()}")


def paper(
    part: option(
        str, "--part", help="A (3x10x10x4: Kx, Ky, theta) or B (2x10x10x4: Kx, Ky)."
    ) = "A",
    epochs: option(
        int, min=1, max=MAX_EPOCHS, help=f"Epochs (the paper: 20000), 1..{MAX_EPOCHS:,}."
    ) = 20000,
    optimizer: option(str, help=_OPTIMIZER_HELP) = "delta",
    lr: LrOpt = 0.2,
    momentum: MomentumOpt = 0.9,
    seed: SeedOpt = 0,
    model: ModelOutOpt = None,
    plot: PlotOpt = None,
) -> None:
    """Train the paper's net on its five published rows and compare with its Table 3.

    Prints desired / empirobot / the paper's final angles side by side, with max error.
    """
    from empirobot.modelfile import check_output_path
    from empirobot.nets.table3 import paper_experiment
    from empirobot.report import terminal_nets as show
    from empirobot.report.figures_bpnet import paper_curve_png

    if model is not None:
        check_output_path(model, suffixes=(".npz",), option="--model")
    if plot is not None:
        check_output_path(plot, suffixes=(".png",), inputs=(model,), option="--plot")
    experiment = paper_experiment(part, optimizer, epochs, lr, momentum, seed)
    con = console()
    con.print(show.paper_header(experiment))
    with show.loss_bar(f"part {experiment.part}", experiment.net) as step:
        result = experiment.run(step)
    for item in show.paper_report(result):
        con.print(item)
    if model is not None:
        con.print(f"model: {result.net.save(model)}")
    if plot is not None:
        con.print(f"learning curve: {paper_curve_png(result, plot)}")


COMMANDS = {"train": train, "predict": predict, "paper": paper}
