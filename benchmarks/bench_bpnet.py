"""BPNet against peers on a smooth image-to-joint mapping (run: python benchmarks/bench_bpnet.py).

The data: a 4-DOF arm (base yaw, shoulder, elbow, wrist pitch) grasps a part seen by a
camera looking down. Features are what the vision front end gives: the part's centroid in
pixels (u, v; a pinhole camera with a slight tilt and radial distortion) and its axis angle
theta (degrees); the grasp point lies on the part's axis 12 mm from the centroid, so theta
matters. Targets are the four joint angles (degrees) from planar 2-link inverse kinematics
in the arm's vertical plane plus the base yaw, wrist pitched to keep the gripper vertical.

Same 3x10x10x4 net (logistic hidden units, linear outputs), same standardised inputs and
targets for every method, 19 and 200 training samples, 1000 held-out samples. Printed: train
time, held-out max / mean absolute joint error (degrees).

Peers: scikit-learn MLPRegressor (sgd with momentum, full batch, 20000 epochs; lbfgs) and
PyTorch SGD when torch is importable. Targets (issue 4): empirobot's delta rule runs 20000
full-batch epochs on 19 samples in <= 1 s and faster than the peers' SGD; empirobot's best
mode matches or beats the best peer's held-out error.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from collections.abc import Callable

import numpy as np

from empirobot.nets.bpnet import BPNet

L1, L2, L_TOOL = 120.0, 110.0, 60.0  # mm: upper arm, forearm, wrist to gripper tip
SHOULDER_Z = 70.0  # mm above the table
GRASP_OFFSET = 12.0  # mm from the centroid along the part's axis
CAM_F, CAM_H, CAM_C = 700.0, 600.0, (320.0, 240.0)  # focal (px), height (mm), centre (px)


def make_data(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(features (n, 3): u px, v px, theta deg; joints (n, 4) deg) of reachable grasps."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(120.0, 210.0, n)  # mm from the base axis
    yaw = rng.uniform(-40.0, 40.0, n)  # deg
    theta = rng.uniform(-80.0, 80.0, n)  # part axis in the image, deg
    gx, gy = r * np.cos(np.radians(yaw)), r * np.sin(np.radians(yaw))  # grasp point, mm
    # centroid = grasp point minus the offset along the part's axis (table frame = image frame)
    cx = gx - GRASP_OFFSET * np.cos(np.radians(theta))
    cy = gy - GRASP_OFFSET * np.sin(np.radians(theta))
    # camera above (x0, y0) = (190, 0), tilted 4 deg about its x axis, radial distortion
    X, Y = cx - 190.0, cy
    tilt = np.radians(4.0)
    Yc = Y * np.cos(tilt) - CAM_H * np.sin(tilt)
    Zc = Y * np.sin(tilt) + CAM_H * np.cos(tilt)
    xn, yn = X / Zc, Yc / Zc
    d = 1.0 - 0.3 * (xn**2 + yn**2)  # barrel distortion
    u = CAM_C[0] + CAM_F * xn * d
    v = CAM_C[1] + CAM_F * yn * d
    # inverse kinematics: wrist point above the grasp, tool vertical
    wz = L_TOOL - SHOULDER_Z  # wrist height relative to the shoulder
    c2 = (r**2 + wz**2 - L1**2 - L2**2) / (2 * L1 * L2)
    if np.any(np.abs(c2) >= 1):
        raise RuntimeError("unreachable sample: fix the workspace bounds")
    elbow = -np.arccos(c2)  # elbow up
    shoulder = np.arctan2(wz, r) - np.arctan2(L2 * np.sin(elbow), L1 + L2 * np.cos(elbow))
    pitch = -np.pi / 2 - shoulder - elbow
    joints = np.c_[yaw, np.degrees(shoulder), np.degrees(elbow), np.degrees(pitch)]
    return np.c_[u, v, theta], joints


def errors(P: np.ndarray, Y: np.ndarray) -> tuple[float, float]:
    e = np.abs(P - Y)
    return float(e.max()), float(e.mean())


def timed(fit: Callable[[], Callable[[np.ndarray], np.ndarray]], repeat: int = 1):
    best, predict = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        predict = fit()
        best = min(best, time.perf_counter() - t0)
    return best, predict


class Std:
    """Standardisation fitted on the training data (what BPNet does inside)."""

    def __init__(self, A: np.ndarray) -> None:
        self.m, self.s = A.mean(0), A.std(0)

    def fwd(self, A: np.ndarray) -> np.ndarray:
        return (A - self.m) / self.s

    def inv(self, A: np.ndarray) -> np.ndarray:
        return A * self.s + self.m


def run(n_train: int, epochs: int, seed: int, repeat: int) -> list[tuple[str, float, float, float]]:
    X, Y = make_data(n_train, seed)
    Xt, Yt = make_data(1000, seed + 1000)
    sx, sy = Std(X), Std(Y)
    rows = []

    def ours(**kw):
        def fit():
            net = BPNet((3, 10, 10, 4), random_state=seed, **kw).fit(X, Y)
            return net.predict

        return fit

    for name, kw, rep in [
        (f"empirobot delta ({epochs} ep)", {"epochs": epochs}, repeat),
        ("empirobot lm (100 it)", {"optimizer": "lm", "epochs": 100}, 1),
        ("empirobot lm (300 it)", {"optimizer": "lm", "epochs": 300}, 1),
        (
            "empirobot lm+L2 (200 it, alpha 1e-3)",
            {"optimizer": "lm", "epochs": 200, "alpha": 1e-3},
            1,
        ),
    ]:
        t, pred = timed(ours(**kw), rep)
        rows.append((name, t, *errors(pred(Xt), Yt)))

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPRegressor

    def skl(alpha: float = 0.0, **kw):
        def fit():
            m = MLPRegressor(
                hidden_layer_sizes=(10, 10),
                activation="logistic",
                random_state=seed,
                alpha=alpha,
                **kw,
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                m.fit(sx.fwd(X), sy.fwd(Y))
            return lambda A: sy.inv(m.predict(sx.fwd(A)))

        return fit

    sgd = dict(solver="sgd", batch_size=n_train, momentum=0.9, nesterovs_momentum=False,
               max_iter=epochs, tol=0.0, n_iter_no_change=epochs + 1, shuffle=False,
               learning_rate="constant")  # fmt: skip
    # sklearn's loss is averaged over the 4 outputs too: lr 0.8 is our 0.2 step; try both
    for lr in (0.2, 0.8):
        t, pred = timed(skl(learning_rate_init=lr, **sgd), repeat)
        rows.append((f"sklearn sgd+momentum lr {lr} ({epochs} ep)", t, *errors(pred(Xt), Yt)))
    lbfgs = dict(solver="lbfgs", max_iter=20000, max_fun=40000, tol=1e-12)
    for alpha in (0.0, 1e-4):
        t, pred = timed(skl(alpha=alpha, **lbfgs), 1)
        rows.append((f"sklearn lbfgs (alpha {alpha:g})", t, *errors(pred(Xt), Yt)))

    try:
        import torch  # noqa: F401
    except ImportError:
        rows.append(("pytorch sgd: torch not installed, skipped", np.nan, np.nan, np.nan))
    else:
        rows.append(torch_sgd(X, Y, Xt, Yt, sx, sy, epochs, seed, repeat))
    return rows


def torch_sgd(X, Y, Xt, Yt, sx, sy, epochs, seed, repeat):  # pragma: no cover - optional
    import torch

    def fit():
        torch.manual_seed(seed)
        net = torch.nn.Sequential(torch.nn.Linear(3, 10), torch.nn.Sigmoid(),
                                  torch.nn.Linear(10, 10), torch.nn.Sigmoid(),
                                  torch.nn.Linear(10, 4)).double()  # fmt: skip
        opt = torch.optim.SGD(net.parameters(), lr=0.2 * 4, momentum=0.9)
        xt = torch.tensor(sx.fwd(X))
        yt = torch.tensor(sy.fwd(Y))
        for _ in range(epochs):
            opt.zero_grad()
            loss = 0.5 * ((net(xt) - yt) ** 2).mean()
            loss.backward()
            opt.step()
        return lambda A: sy.inv(net(torch.tensor(sx.fwd(A))).detach().numpy())

    t, pred = timed(fit, repeat)
    return (f"pytorch sgd+momentum ({epochs} ep)", t, *errors(pred(Xt), Yt))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--epochs", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3, help="timing: best of N for SGD runs")
    args = ap.parse_args()
    from scipy.special import expit  # noqa: F401  (import cost outside the timings)

    BPNet((3, 4), epochs=2).fit(np.eye(3), np.ones((3, 4)))  # warm up
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{os.cpu_count()} CPUs, load average {load:.2f} (timings are best of {args.repeat} "
          "for the SGD runs; empirobot trains with one BLAS thread)")  # fmt: skip
    for n in (19, 200):
        print(f"\n{n} training samples, 1000 held out; 3x10x10x4, logistic hidden, linear out")
        print(f"{'method':44s} {'train s':>9s} {'max err':>9s} {'mean err':>9s}  (degrees)")
        rows = run(n, args.epochs, args.seed, args.repeat)
        for name, t, mx, mn in rows:
            print(f"{name:44s} {t:9.3f} {mx:9.3f} {mn:9.4f}")
        ours = [r for r in rows if r[0].startswith("empirobot") and np.isfinite(r[3])]
        peers = [r for r in rows if not r[0].startswith("empirobot") and np.isfinite(r[3])]
        best_ours = min(ours, key=lambda r: r[3])
        best_peer = min(peers, key=lambda r: r[3])
        delta = next(r for r in rows if r[0].startswith("empirobot delta"))
        sgd = min((r for r in peers if "sgd" in r[0]), key=lambda r: r[1])
        print(
            f"best empirobot: {best_ours[0]} mean {best_ours[3]:.4f} deg; best peer: "
            f"{best_peer[0]} mean {best_peer[3]:.4f} deg -> "
            f"{'matches or beats' if best_ours[3] <= best_peer[3] * 1.0 else 'WORSE THAN'} peer"
        )
        print(f"delta rule {delta[1]:.3f} s vs fastest peer SGD {sgd[1]:.3f} s "
              f"({sgd[1] / delta[1]:.1f}x)")  # fmt: skip


if __name__ == "__main__":
    main()
