"""Where the gripper must appear in the image: image targets learned from teaching.

When the teacher shows a grasp, the camera sees the gripper's marker at the grasp point;
when it shows a placement, the marker over B. These models learn, by linear least squares
on the taught examples, the marker's pixel from the part's features, with no camera
calibration:

- grasp: ``(u, v) = W_a^T [1, Kx, Ky, cos h, sin h]`` for part A with heading h. The
  cos/sin terms carry the grasp point's offset from the centroid along the part's axis
  (an offset rotated by h); the Kx, Ky terms absorb parallax (the marker is lower than
  A's top face) and lens distortion to first order.
- place: ``(u, v) = W_b^T [1, Kx, Ky]`` for part B.

A small ridge penalty keeps the fit defined with few examples. Pixels and degrees in the
image frame (x right, y down, angles from +x towards +y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from empirobot.errors import EmpirobotError


def grasp_basis(kx: np.ndarray, ky: np.ndarray, heading_deg: np.ndarray) -> np.ndarray:
    """The grasp model's regressors (n, 5): 1, Kx, Ky, cos h, sin h (pixels, degrees)."""
    h = np.deg2rad(np.asarray(heading_deg, dtype=float))
    kx, ky = np.asarray(kx, dtype=float), np.asarray(ky, dtype=float)
    return np.column_stack([np.ones_like(kx), kx, ky, np.cos(h), np.sin(h)])


def place_basis(kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
    """The place model's regressors (n, 3): 1, Kx, Ky (pixels)."""
    kx, ky = np.asarray(kx, dtype=float), np.asarray(ky, dtype=float)
    return np.column_stack([np.ones_like(kx), kx, ky])


def _ridge(F: np.ndarray, Y: np.ndarray, ridge: float) -> np.ndarray:
    """Least squares with a ridge penalty on all but the constant term, the regressors
    centred so the penalty does not depend on where the image origin is."""
    mu = F[:, 1:].mean(axis=0)
    Fc = F[:, 1:] - mu
    Yc = Y - Y.mean(axis=0)
    W = np.linalg.solve(Fc.T @ Fc + ridge * np.eye(Fc.shape[1]), Fc.T @ Yc)
    w0 = Y.mean(axis=0) - mu @ W
    return np.vstack([w0, W])


@dataclass
class ImageTargets:
    """The two target models; ``fit`` needs at least 3 grasp and 2 place examples."""

    ridge: float = 1e-3
    grasp_w_: np.ndarray | None = None
    place_w_: np.ndarray | None = None

    def fit(
        self,
        grasp_features: np.ndarray,
        grasp_marker_px: np.ndarray,
        place_features: np.ndarray,
        place_marker_px: np.ndarray,
    ) -> ImageTargets:
        """Fit from taught examples: grasp_features (n, 3) = Kx, Ky, heading (px, deg) of A
        with the marker pixels (n, 2) seen at the taught grasps; place_features (m, 2) =
        Kx, Ky of B with the marker pixels (m, 2) at the taught placements."""
        ga, gm = np.asarray(grasp_features, float), np.asarray(grasp_marker_px, float)
        pb, pm = np.asarray(place_features, float), np.asarray(place_marker_px, float)
        if ga.ndim != 2 or ga.shape[1] != 3 or gm.shape != (ga.shape[0], 2):
            raise ValueError("grasp examples: features (n, 3) and marker pixels (n, 2)")
        if pb.ndim != 2 or pb.shape[1] != 2 or pm.shape != (pb.shape[0], 2):
            raise ValueError("place examples: features (m, 2) and marker pixels (m, 2)")
        if ga.shape[0] < 3 or pb.shape[0] < 2:
            raise EmpirobotError(
                f"the image targets need at least 3 taught grasps and 2 placements, got"
                f" {ga.shape[0]} and {pb.shape[0]}"
            )
        for name, arr in (("grasp", ga), ("grasp marker", gm), ("place", pb), ("mk", pm)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} examples contain NaN or inf")
        self.grasp_w_ = _ridge(grasp_basis(ga[:, 0], ga[:, 1], ga[:, 2]), gm, self.ridge)
        self.place_w_ = _ridge(place_basis(pb[:, 0], pb[:, 1]), pm, self.ridge)
        return self

    def _check(self) -> None:
        if self.grasp_w_ is None or self.place_w_ is None:
            raise EmpirobotError("the image targets are not fitted: teach the robot first")

    def grasp_px(self, kx: float, ky: float, heading_deg: float) -> np.ndarray:
        """Where the marker must be (u, v) to grasp A seen at (Kx, Ky, heading)."""
        self._check()
        return (
            grasp_basis(np.array([kx]), np.array([ky]), np.array([heading_deg])) @ self.grasp_w_
        )[0]

    def place_px(self, kx: float, ky: float) -> np.ndarray:
        """Where the marker must be (u, v) to put A on B seen at (Kx, Ky)."""
        self._check()
        return (place_basis(np.array([kx]), np.array([ky])) @ self.place_w_)[0]
