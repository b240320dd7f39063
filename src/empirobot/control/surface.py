"""The task surface: grasps and placements happen at table height with a vertical approach.

Every taught grasp puts the tool at the height of A's grasp point, and every placement at
the height of B's top, with the gripper pointing down. In the arm's own nominal frame
(cell.toml's geometry, no calibration) those taught poses lie on a smooth surface: height
and approach pitch as functions of the tool's horizontal position, bent a little by the
servos' unknown offsets. `TaskSurface` fits that surface (a quadratic in x, y by ridge
least squares) and moves any proposed joint vector onto it, keeping its horizontal
position. A net extrapolating far from its examples is then never sent into the table, and
its remaining error is horizontal, which the camera can see and correct.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from empirobot.config import ArmGeometry
from empirobot.errors import EmpirobotError
from empirobot.robot import kinematics as kin


def _basis(xy: np.ndarray) -> np.ndarray:
    """Quadratic regressors (n, 6) of horizontal positions (n, 2), in metres (for
    conditioning): 1, x, y, x^2, x y, y^2."""
    x, y = xy[:, 0] / 1000.0, xy[:, 1] / 1000.0
    return np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])


@dataclass
class TaskSurface:
    """Height (mm) and approach pitch (degrees) of the tool as functions of its horizontal
    position (mm), in the arm's nominal frame, fitted on taught joint vectors."""

    geometry: ArmGeometry
    ridge: float = 1e-6
    coef_: np.ndarray | None = None  # (6, 2): height, pitch

    def fit(self, q_deg: np.ndarray) -> TaskSurface:
        """Fit on taught joint vectors (n, 4), degrees; n >= 3 (a plane is fitted below 6)."""
        q = np.atleast_2d(np.asarray(q_deg, dtype=float))
        if q.ndim != 2 or q.shape[1] != 4 or len(q) < 3:
            raise EmpirobotError(f"the task surface needs at least 3 taught poses, got {len(q)}")
        p = np.stack([kin.tool_position(v, self.geometry) for v in q])
        pitch = np.array([kin.tool_pitch_deg(v) for v in q])
        F = _basis(p[:, :2])
        if len(q) < 8:
            F[:, 3:] = 0.0  # too few poses for curvature: a plane
        Y = np.column_stack([p[:, 2], pitch])
        A = F.T @ F + self.ridge * np.diag([0.0, 1, 1, 1, 1, 1])
        self.coef_ = np.linalg.lstsq(A, F.T @ Y, rcond=None)[0]
        return self

    def at(self, xy_mm: np.ndarray) -> tuple[float, float]:
        """(height mm, pitch deg) of the surface at a horizontal position (2,)."""
        if self.coef_ is None:
            raise EmpirobotError("the task surface is not fitted: teach the robot first")
        h, pitch = (_basis(np.asarray(xy_mm, dtype=float)[None, :2]) @ self.coef_)[0]
        return float(h), float(pitch)

    def project(
        self, q_deg: np.ndarray, *, height_tol_mm: float = 1.5, pitch_tol_deg: float = 3.0
    ) -> np.ndarray:
        """``q_deg`` moved onto the surface (same horizontal tool position, nominal frame)
        when its height is off by more than ``height_tol_mm`` or its pitch by more than
        ``pitch_tol_deg``; otherwise, and when the projected pose is out of reach,
        ``q_deg`` itself (a net that reproduces its examples is left alone)."""
        q = np.asarray(q_deg, dtype=float)
        p = kin.tool_position(q, self.geometry)
        h, pitch = self.at(p[:2])
        if abs(p[2] - h) <= height_tol_mm and abs(kin.tool_pitch_deg(q) - pitch) <= pitch_tol_deg:
            return q
        try:
            return kin.ik(np.array([p[0], p[1], h]), pitch, self.geometry)
        except EmpirobotError:
            return q
