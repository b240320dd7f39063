"""The paper's ART-1 Simulator as a training run: a first pass that shows, for each input,
the category it came to and the search iterations it took (eq. 7-9), then passes over all
inputs until one changes no template.

    net = new_art1(vigilance=0.8)
    log = simulate(net, X, max_passes=100)   # X: bool (n, 6400), the blobs' patterns
    log.first_pass[0].category, log.passes, log.stable
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError
from empirobot.nets.art1 import ART1, Explanation


@dataclass(frozen=True)
class Presentation:
    """One input of the first pass. category: the node it resonated with (-1: none, F2 is
    full); new: it committed a new category; similarity: |I AND T| / |I| (eq. 8) against
    the category's template before learning (for a new one, see `Explanation`);
    iterations: the F2 nodes the search tried."""

    category: int
    new: bool
    similarity: float
    iterations: int


@dataclass(frozen=True)
class TrainingLog:
    """A run of `simulate`: the first pass, one entry per input in order; passes: all
    passes made, the first included; stable: the last pass changed no template."""

    first_pass: tuple[Presentation, ...]
    passes: int
    stable: bool
    n_categories: int

    @property
    def n_inputs(self) -> int:
        return len(self.first_pass)


def new_art1(
    vigilance: float = 1.0,
    L: float = 3.0,
    initial: int = 19,
    max_categories: int | None = None,
    dynamics: str = "fast",
) -> ART1:
    """An untrained ART1 from option values; EmpirobotError for a bad one."""
    try:
        return ART1(vigilance, L, initial, max_categories, dynamics)  # type: ignore[arg-type]
    except ValueError as exc:
        raise EmpirobotError(str(exc)) from None


def first_pass(net: ART1, X: np.ndarray) -> tuple[Presentation, ...]:
    """Present each row of X once, in order, learning as it goes (`ART1.partial_fit`)."""
    out = []
    for x in X:
        if hasattr(net, "n_features_in_"):
            e = net.explain(x)
            new, sim, its = e.new_category, e.similarity, e.iterations
        else:  # the very first input: the first uncommitted node takes it
            new, sim, its = True, 1.0, 1
        net.partial_fit(x)
        j = int(net.labels_[0])
        out.append(Presentation(j, new and j >= 0, sim, its))
    return tuple(out)


def simulate(
    net: ART1,
    X: np.ndarray,
    max_passes: int = 100,
    on_first_pass: Callable[[tuple[Presentation, ...]], Any] | None = None,
) -> TrainingLog:
    """`first_pass`, then whole passes over X until one changes nothing, at most
    `max_passes` passes in all. `on_first_pass` sees the first pass before the others run.

    Two bars and a disc of 3 pixels each: two categories, stable after the second pass.

    >>> X = np.array([[1, 1, 1, 0, 0, 0], [1, 1, 1, 0, 0, 0], [0, 0, 0, 1, 1, 1]], bool)
    >>> log = simulate(ART1(vigilance=0.9, n_initial=0), X)
    >>> [(p.category, p.new, p.iterations) for p in log.first_pass]
    [(0, True, 1), (0, False, 1), (1, True, 2)]
    >>> log.passes, log.stable, log.n_categories
    (2, True, 2)
    """
    X = np.asarray(X)
    first = first_pass(net, X)
    if on_first_pass is not None:
        on_first_pass(first)
    n = 1
    changed = True
    while changed and n < max_passes:
        net.partial_fit(X)
        changed = net.changed_
        n += 1
    return TrainingLog(first, n, not changed, net.n_categories_)


def classify_patterns(
    net: ART1, X: np.ndarray, model: str | Path = "the network"
) -> tuple[Explanation, ...]:
    """The search for each row of X (bool (n, M)) against a trained net, without
    learning; EmpirobotError (naming `model`) when M is not the width the net takes."""
    if len(X) and X[0].size != net.n_features_in_:
        raise EmpirobotError(
            f"{model}: the network takes {net.n_features_in_} inputs, the patterns have {X[0].size}"
        )
    return tuple(net.explain(x) for x in X)
