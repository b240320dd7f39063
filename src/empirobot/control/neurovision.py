"""The neural controller of the paper (section 4.2): image features straight to joint
angles with two backprop networks, no camera calibration.

- net A maps part A's features (Kx, Ky in pixels, theta in degrees, eq. 2 and 6) to the four
  joint angles that grasp A (the paper's 3 x 10 x 10 x 4 net);
- net B maps part B's features (Kx, Ky) to the joints that put A on B (2 x 10 x 10 x 4).

Training follows the paper (the generalised delta rule for ``epochs`` iterations, 20000 in
the paper) and then polishes the weights with Levenberg-Marquardt, which reaches far lower
error on a few dozen examples. Retraining as experience grows starts from the current
weights (warm start).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from empirobot.errors import EmpirobotError
from empirobot.nets.bpnet import BPNet
from empirobot.vision.perceive import Blob


def features_a(blob: Blob) -> np.ndarray:
    """Net A's inputs for a blob: (Kx, Ky, theta_deg); theta is 0 when undefined."""
    theta = blob.theta_deg if np.isfinite(blob.theta_deg) else 0.0
    return np.array([blob.kx, blob.ky, theta])


def features_b(blob: Blob) -> np.ndarray:
    """Net B's inputs for a blob: (Kx, Ky), pixels."""
    return np.array([blob.kx, blob.ky])


@dataclass
class NeuroVisionController:
    """The two networks and how they are trained (see the module docstring).

    ``delta_epochs``: iterations of the delta rule (the paper's 20000); ``lm_iterations``:
    Levenberg-Marquardt iterations after it (0: none); ``alpha``: L2 penalty of the LM
    polish, which keeps a net trained on few examples smooth between them.
    """

    layers_a: Sequence[int] = (3, 10, 10, 4)
    layers_b: Sequence[int] = (2, 10, 10, 4)
    delta_epochs: int = 20000
    lm_iterations: int = 300
    retrain_lm_iterations: int = 60
    alpha: float = 1e-6
    seed: int = 0
    net_a_: BPNet | None = field(default=None, init=False)
    net_b_: BPNet | None = field(default=None, init=False)

    def _new_net(self, layers: Sequence[int], offset: int) -> BPNet:
        return BPNet(
            layers=tuple(layers),
            activation="sigmoid",
            optimizer="delta",
            epochs=self.delta_epochs,
            random_state=self.seed + offset,
        )

    @staticmethod
    def _train(net: BPNet, X: np.ndarray, Y: np.ndarray, lm_iter: int, alpha: float, warm: bool):
        if not warm and net.epochs > 0:
            net.fit(X, Y)
            warm = True
        if lm_iter > 0:
            net.optimizer, net.epochs, net.alpha = "lm", lm_iter, alpha
            net.fit(X, Y, warm_start=warm)
        return net

    def fit(
        self, Xa: np.ndarray, Qa: np.ndarray, Xb: np.ndarray, Qb: np.ndarray
    ) -> NeuroVisionController:
        """Train both nets from scratch on (features, joints) examples; returns self."""
        if len(Xa) < 2 or len(Xb) < 2:
            raise EmpirobotError(
                f"the nets need at least 2 taught examples each, got {len(Xa)} and {len(Xb)}"
            )
        self.net_a_ = self._train(
            self._new_net(self.layers_a, 0), Xa, Qa, self.lm_iterations, self.alpha, warm=False
        )
        self.net_b_ = self._train(
            self._new_net(self.layers_b, 1), Xb, Qb, self.lm_iterations, self.alpha, warm=False
        )
        return self

    def retrain(
        self, Xa: np.ndarray, Qa: np.ndarray, Xb: np.ndarray, Qb: np.ndarray
    ) -> NeuroVisionController:
        """Continue training on a grown example set, from the current weights."""
        if self.net_a_ is None or self.net_b_ is None:
            return self.fit(Xa, Qa, Xb, Qb)
        self._train(self.net_a_, Xa, Qa, self.retrain_lm_iterations, self.alpha, warm=True)
        self._train(self.net_b_, Xb, Qb, self.retrain_lm_iterations, self.alpha, warm=True)
        return self

    def _check(self) -> tuple[BPNet, BPNet]:
        if self.net_a_ is None or self.net_b_ is None:
            raise EmpirobotError("the networks are not trained: teach the robot first")
        return self.net_a_, self.net_b_

    def grasp(self, X: np.ndarray) -> np.ndarray:
        """Joints (n, 4), degrees, that grasp A for net-A features X (n, 3)."""
        return self._check()[0].predict(np.atleast_2d(X))

    def place(self, X: np.ndarray) -> np.ndarray:
        """Joints (n, 4), degrees, that place A on B for net-B features X (n, 2)."""
        return self._check()[1].predict(np.atleast_2d(X))

    def save(self, folder: str | Path) -> None:
        """Write ``net_a.npz`` and ``net_b.npz`` into ``folder`` (atomically, each)."""
        a, b = self._check()
        folder = Path(folder)
        a.save(folder / "net_a.npz")
        b.save(folder / "net_b.npz")

    def load(self, folder: str | Path) -> NeuroVisionController:
        """Read the nets written by `save`; returns self."""
        folder = Path(folder)
        self.net_a_ = BPNet.load(folder / "net_a.npz")
        self.net_b_ = BPNet.load(folder / "net_b.npz")
        return self
