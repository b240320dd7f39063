"""The paper's Tables 2-3 experiment: train its net (3x10x10x4 for part A, 2x10x10x4 for B)
on its five published rows and compare the angles it gives with the paper's Table 3.

    experiment = paper_experiment("A", epochs=20000)   # the net, not yet trained
    result = experiment.run()                          # -> PaperResult
    result.ours.max_abs, result.theirs.max_abs         # degrees: ~1e-8 against 1.0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from empirobot.datasets import JOINT_NAMES, PartRows, paper_rows
from empirobot.errors import EmpirobotError
from empirobot.nets.bpnet import BPNet
from empirobot.nets.bpnet_simulator import Step, fit_in_steps, make_net
from empirobot.nets.metrics import JointErrors, joint_errors


@dataclass(frozen=True)
class PaperResult:
    """The trained net against the paper's, on the published rows.

    predicted: (5, 4) degrees, the trained net's angles for Table 1's features. ours,
    theirs: the errors of `predicted` and of the paper's Table 3 against Table 2's desired
    angles. seconds: the time the fit took.
    """

    rows: PartRows
    net: BPNet
    predicted: np.ndarray
    ours: JointErrors
    theirs: JointErrors
    seconds: float

    @property
    def paper_loss(self) -> float:
        """The paper's Table 3 error as a training MSE in the net's scaled units (the level
        its learning curve would have to reach to match the paper)."""
        scaled = (self.rows.final - self.rows.desired) / self.net.y_scale_
        return float(np.mean(scaled**2))


@dataclass(frozen=True)
class PaperExperiment:
    """The paper's rows of one part and the untrained net of its architecture."""

    rows: PartRows
    net: BPNet

    @property
    def part(self) -> str:
        return self.rows.part

    def run(self, step: Step | None = None) -> PaperResult:
        """Train the net on Table 1 -> Table 2 (`step` follows the fit, see `fit_in_steps`)
        and score it and the paper's Table 3 against Table 2."""
        rows = self.rows
        seconds = fit_in_steps(
            self.net,
            rows.features,
            rows.desired,
            step,
            input_names=list(rows.feature_names),
            output_names=list(JOINT_NAMES),
        )
        predicted = self.net.predict(rows.features)
        return PaperResult(
            rows=rows,
            net=self.net,
            predicted=predicted,
            ours=joint_errors(rows.desired, predicted),
            theirs=joint_errors(rows.desired, rows.final),
            seconds=seconds,
        )


def paper_experiment(
    part: str,
    optimizer: str = "delta",
    epochs: int = 20000,
    lr: float = 0.2,
    momentum: float = 0.9,
    seed: int = 0,
) -> PaperExperiment:
    """The experiment for part "A" or "B" (case and spaces ignored), full-batch training
    with no weight penalty; EmpirobotError for another part or a bad parameter."""
    key = part.strip().upper()
    if key not in ("A", "B"):
        raise EmpirobotError(f"--part must be A or B, got {part!r}")
    rows = paper_rows()[key]
    net = make_net(rows.layers, optimizer, epochs, lr, momentum, "full", seed, 0.0)
    return PaperExperiment(rows, net)
