"""The paper's error figures for joint angles, computed from desired and final angles.

Definitions (e = final - desired, degrees, shape (n, 4)):

- ``abs_errors``      |e|, per sample and joint, degrees.
- ``per_joint_max``   max over samples of |e|, per joint (4,), degrees.
- ``per_joint_mean``  mean over samples of |e|, per joint (4,), degrees.
- ``max_abs``         max of |e| over everything, degrees (the paper's "errors up to").
- ``mean_abs``        mean of |e| over everything, degrees.
- ``relative_error``  ``max_abs / reference_deg``: the largest error as a fraction of a
  reference angle, 90 degrees by default (a servo's half range).
- ``relative_to_desired``  ``sum|e| / sum|desired|``: the usual L1 relative error.
- ``accuracy``        ``1 - mean_abs / reference_deg``.

Can the paper's figures be recovered? The paper does not define them and publishes only
5 of its 19 rows (Tables 2-3, all learned patterns), so not uniquely. Worked out on those
five rows (tests/test_bpnet_metrics.py checks these numbers):

- "accuracy 99.6 %" (learned patterns): the only simple reading that gives it is a mean
  absolute error relative to 90 degrees. Part A: mean|e| = 0.325 deg, 1 - 0.325/90 =
  99.64 %. Part B as printed: mean|e| = 0.875 deg -> 99.03 % (the B row 2 th3 entry, 7.5
  desired vs 17.5 final, adds 10 deg); if that entry is a misprint (error 0): 0.375 deg ->
  99.58 %; A and B together with that correction: 99.61 %. Other readings miss it: mean
  |e| / 180 deg gives 99.82 % (A), sum|e| / sum|desired| gives 97.64 % (A), the L2
  relative error 96.93 % (A).
- "relative error 5.5 %" (not-learned patterns, "errors up to 5 degrees"): no not-learned
  rows are published, so it cannot be recomputed; it is consistent with the same
  reference, 5 deg / 90 deg = 5.56 % (the largest error relative to 90 degrees), which is
  what ``relative_error`` computes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REFERENCE_DEG = 90.0


@dataclass(frozen=True)
class JointErrors:
    """Errors of final joint angles against desired ones; see the module docstring."""

    abs_errors: np.ndarray
    per_joint_max: np.ndarray
    per_joint_mean: np.ndarray
    max_abs: float
    mean_abs: float
    relative_error: float
    relative_to_desired: float
    accuracy: float
    reference_deg: float

    def summary(self) -> str:
        """One line: max, mean, relative error and accuracy."""
        return (
            f"max |error| {self.max_abs:.4g} deg, mean {self.mean_abs:.4g} deg, relative "
            f"{100 * self.relative_error:.3g} % (of {self.reference_deg:g} deg), accuracy "
            f"{100 * self.accuracy:.4g} %"
        )


def joint_errors(
    desired: np.ndarray, final: np.ndarray, *, reference_deg: float = REFERENCE_DEG
) -> JointErrors:
    """The paper's metrics for `final` against `desired` joint angles, both (n, n_joints)
    or (n_joints,), degrees. `reference_deg` (> 0) is the angle errors are related to."""
    d = np.asarray(desired, dtype=float)
    f = np.asarray(final, dtype=float)
    if d.ndim == 1:
        d = d[None, :]
    if f.ndim == 1:
        f = f[None, :]
    if d.shape != f.shape or d.ndim != 2 or d.size == 0:
        raise ValueError(
            f"desired and final must have the same non-empty (n, n_joints) shape, got "
            f"{np.shape(desired)} and {np.shape(final)}"
        )
    if not (np.isfinite(d).all() and np.isfinite(f).all()):
        raise ValueError("desired and final must be finite (no NaN or inf)")
    if not (np.isfinite(reference_deg) and reference_deg > 0):
        raise ValueError(f"reference_deg must be > 0, got {reference_deg}")
    e = np.abs(f - d)
    mean_abs = float(e.mean())
    max_abs = float(e.max())
    total = float(np.abs(d).sum())
    return JointErrors(
        abs_errors=e,
        per_joint_max=e.max(axis=0),
        per_joint_mean=e.mean(axis=0),
        max_abs=max_abs,
        mean_abs=mean_abs,
        relative_error=max_abs / reference_deg,
        relative_to_desired=float(e.sum()) / total if total > 0 else float("nan"),
        accuracy=1.0 - mean_abs / reference_deg,
        reference_deg=float(reference_deg),
    )
