"""The paper's BPnet simulator: a backprop net built from command-line values and checked
against this machine's limits (`make_net`, `check_size`), trained with its progress
reported in steps (`fit_in_steps`, `fit_and_score`), and predicting the rows of a CSV
file (`predict_csv`).

Every refusal is an EmpirobotError whose message names the option (``--layers``,
``--batch``) or the optimizer's parameter that was wrong.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError
from empirobot.nets.bpnet import BPNet
from empirobot.nets.columns import TrainingData, read_csv_columns
from empirobot.nets.metrics import JointErrors, joint_errors

MAX_LAYER_SIZE = 1000
MAX_LAYERS = 12
MAX_LM_JACOBIAN = 25_000_000
MAX_LM_WEIGHTS = 5_000
"""Levenberg-Marquardt keeps a Jacobian of rows x outputs x weights numbers (8 bytes each)."""

Step = Callable[[int, float | None], None]
"""``step(epochs, loss)``: `epochs` more epochs are done; the last training MSE (scaled
units), None when no epoch ran."""


def parse_batch(text: str) -> str | int:
    """``full``, ``online`` or a mini-batch size (the ``--batch`` option).

    >>> parse_batch("full"), parse_batch("32")
    ('full', 32)
    """
    if text in ("full", "online"):
        return text
    try:
        return int(text)
    except ValueError:
        raise EmpirobotError(f"--batch must be full, online or a size, got {text!r}") from None


def parse_layers(text: str, n_in: int, n_out: int) -> tuple[int, ...]:
    """Layer sizes from ``--layers`` (e.g. "3,10,10,4"), which must start with the data's
    `n_in` input columns and end with its `n_out` output columns; "" gives two hidden
    layers of 10, as the paper's nets have.

    >>> parse_layers("3,10,10,4", 3, 4), parse_layers("", 2, 4)
    ((3, 10, 10, 4), (2, 10, 10, 4))
    """
    text = text or f"{n_in},10,10,{n_out}"
    try:
        layers = tuple(int(s) for s in text.split(","))
    except ValueError:
        raise EmpirobotError(f"--layers must be sizes like 3,10,10,4, got {text!r}") from None
    if not 2 <= len(layers) <= MAX_LAYERS or min(layers) < 1:
        raise EmpirobotError(f"--layers needs 2..{MAX_LAYERS} positive sizes, got {text!r}")
    if max(layers) > MAX_LAYER_SIZE:
        raise EmpirobotError(
            f"--layers {text}: a layer of {max(layers):,} units, above the limit of"
            f" {MAX_LAYER_SIZE:,}"
        )
    if layers[0] != n_in or layers[-1] != n_out:
        raise EmpirobotError(
            f"--layers {text} does not match the data: {n_in} input column(s) and {n_out} "
            f"output column(s) need layers {n_in},...,{n_out}"
        )
    return layers


def make_net(
    layers: tuple[int, ...],
    optimizer: str,
    epochs: int | None,
    lr: float,
    momentum: float,
    batch: str,
    seed: int,
    alpha: float,
    activation: str = "sigmoid",
) -> BPNet:
    """An unfitted BPNet from option values, its parameters checked (EmpirobotError)."""
    net = BPNet(
        layers,
        activation=activation,
        optimizer=optimizer,
        epochs=epochs,
        learning_rate=lr,
        momentum=momentum,
        batch=parse_batch(batch),
        alpha=alpha,
        random_state=seed,
    )
    try:
        net._check_params()
    except ValueError as exc:
        raise EmpirobotError(str(exc)) from None
    return net


def check_size(net: BPNet, n_rows: int) -> None:
    """Refuse a Levenberg-Marquardt fit whose Jacobian or normal equations would not fit in
    memory (rows x outputs x weights numbers, and weights x weights)."""
    if net.optimizer != "lm":
        return
    p, k = net.n_params_, net.layers[-1]
    size = n_rows * k * p
    if p > MAX_LM_WEIGHTS or size > MAX_LM_JACOBIAN:
        raise EmpirobotError(
            f"lm: a net of {p:,} weights on {n_rows} rows x {k} outputs needs a Jacobian of"
            f" {size:,} numbers; the limits are {MAX_LM_WEIGHTS:,} weights and"
            f" {MAX_LM_JACOBIAN:,} Jacobian entries: use --optimizer delta or smaller --layers"
        )


def fit_in_steps(
    net: BPNet, X: Any, Y: Any, step: Step | None = None, *, steps: int = 200, **fit_kw: Any
) -> float:
    """``net.fit(X, Y, **fit_kw)``, calling `step` about `steps` times on the way and once
    at the end with the epochs left; returns the seconds taken. Bad data (ValueError)
    becomes an EmpirobotError; a diverged fit raises `TrainingDivergedError`."""
    total = net.resolved_epochs()
    every = max(1, total // steps)
    done = 0

    def callback(epoch: int, loss: float) -> bool:
        nonlocal done
        if step is not None and epoch - done >= every:
            step(epoch - done, loss)
            done = epoch
        return False

    t0 = time.perf_counter()
    try:
        net.fit(X, Y, callback=callback, **fit_kw)
    except ValueError as exc:
        raise EmpirobotError(str(exc)) from None
    if step is not None:
        step(max(0, total - done), net.loss_curve_[-1] if net.loss_curve_ else None)
    return time.perf_counter() - t0


@dataclass(frozen=True)
class FitResult:
    """A net trained on `data`: the seconds the fit took and the net's errors on the
    training rows (`JointErrors`, in the outputs' units)."""

    net: BPNet
    data: TrainingData
    seconds: float
    errors: JointErrors


def fit_and_score(net: BPNet, data: TrainingData, step: Step | None = None) -> FitResult:
    """Train `net` on `data` and score it on the same rows (`check_size` it first)."""
    seconds = fit_in_steps(
        net,
        data.X,
        data.Y,
        step,
        input_names=list(data.input_names),
        output_names=list(data.output_names),
    )
    return FitResult(net, data, seconds, joint_errors(data.Y, net.predict(data.X)))


@dataclass(frozen=True)
class Predictions:
    """A trained net's outputs P (n, outputs) for the inputs X (n, inputs) of a CSV file,
    under the model's column names; errors against the file's own output columns when it
    has them, else None."""

    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    X: np.ndarray
    P: np.ndarray
    errors: JointErrors | None

    @property
    def header(self) -> list[str]:
        return [*self.input_names, *self.output_names]

    @property
    def rows(self) -> list[list[float]]:
        """Each row's inputs then outputs, as `write_csv` takes them."""
        return [list(x) + list(p) for x, p in zip(self.X, self.P, strict=True)]


def predict_csv(model: Path, data: Path) -> Predictions:
    """The predictions of the net saved in `model` (by `BPNet.save`) for the rows of the
    CSV file `data`, read by the input column names the net was trained with."""
    net = BPNet.load(model)
    in_names = getattr(net, "input_names_", None)
    out_names = getattr(net, "output_names_", None) or [f"y{i + 1}" for i in range(net.layers[-1])]
    if not in_names:
        raise EmpirobotError(
            f"{model}: the model has no input column names (train it with `empirobot bpnet train`)"
        )
    X = read_csv_columns(data, in_names)
    P = net.predict(X)
    try:
        errors: JointErrors | None = joint_errors(read_csv_columns(data, out_names), P)
    except EmpirobotError:
        errors = None
    return Predictions(tuple(in_names), tuple(out_names), X, P, errors)
