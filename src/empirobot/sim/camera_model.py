"""Pinhole camera with OpenCV lens distortion, looking down on the table.

World frame = robot base frame (mm, z up, x forward). The nominal orientation looks straight
down with image x = world -y and image y = world -x (the robot stands below the image's
bottom edge); `rotation_deg` tilts the camera about its own x, y, z axes. Image coordinates:
x right, y down, pixels, origin at the top-left pixel's centre (so the principal point of a
640 x 480 image is near (319.5, 239.5)).

Projection uses `cv2.projectPoints`; back-projection uses `cv2.undistortPoints`
(iterated to 1e-12) and a
ray-plane intersection.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from empirobot.config import CameraConfig, SimConfig

# camera axes (columns) in world coordinates for the nominal look-down pose
_R_WORLD_CAM_NOMINAL = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def _rot_xyz(deg: np.ndarray) -> np.ndarray:
    rx, ry, rz = np.radians(np.asarray(deg, dtype=float))
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


@dataclass(frozen=True, eq=False)
class CameraModel:
    """A calibrated camera: intrinsics K (3, 3), distortion (5,), world->camera pose."""

    K: np.ndarray  # (3, 3) intrinsic matrix, pixels
    dist: np.ndarray  # (5,) OpenCV k1, k2, p1, p2, k3
    R_world_cam: np.ndarray  # (3, 3) camera axes in world coordinates (columns)
    position_mm: np.ndarray  # (3,) camera centre in the world frame
    width: int = 640
    height: int = 480

    @classmethod
    def from_config(cls, cfg: CameraConfig) -> CameraModel:
        """The camera described by a (nominal) CameraConfig."""
        K = np.array(
            [[cfg.focal_px, 0.0, cfg.cx_px], [0.0, cfg.focal_px, cfg.cy_px], [0.0, 0.0, 1.0]]
        )
        R = _R_WORLD_CAM_NOMINAL @ _rot_xyz(np.asarray(cfg.rotation_deg))
        return cls(
            K=K,
            dist=np.asarray(cfg.distortion, dtype=float),
            R_world_cam=R,
            position_mm=np.asarray(cfg.position_mm, dtype=float),
            width=cfg.width_px,
            height=cfg.height_px,
        )

    @classmethod
    def perturbed(cls, cfg: CameraConfig, sim: SimConfig, seed: int) -> CameraModel:
        """A 'true' camera that differs from the nominal `cfg` by seeded uniform errors of the
        sizes in `sim` (position, tilt, focal length, principal point, k1)."""
        rng = np.random.default_rng(seed)

        def u(scale: float, n: int | None = None) -> np.ndarray | float:
            return rng.uniform(-scale, scale, size=n)

        f = cfg.focal_px * (1.0 + u(sim.camera_focal_error_frac))
        dist = np.array(cfg.distortion, dtype=float)
        dist[0] += u(sim.camera_distortion_error)
        true = CameraConfig(
            width_px=cfg.width_px,
            height_px=cfg.height_px,
            focal_px=float(f),
            cx_px=float(cfg.cx_px + u(sim.camera_centre_error_px)),
            cy_px=float(cfg.cy_px + u(sim.camera_centre_error_px)),
            position_mm=tuple(np.asarray(cfg.position_mm) + u(sim.camera_position_error_mm, 3)),
            rotation_deg=tuple(np.asarray(cfg.rotation_deg) + u(sim.camera_rotation_error_deg, 3)),
            distortion=tuple(float(x) for x in dist),
        )
        return cls.from_config(true)

    @property
    def rvec(self) -> np.ndarray:
        """Rodrigues vector (3,) of the world->camera rotation."""
        return cv2.Rodrigues(np.ascontiguousarray(self.R_world_cam.T))[0].ravel()

    @property
    def tvec(self) -> np.ndarray:
        """Translation (3,) of the world->camera transform, mm."""
        return -self.R_world_cam.T @ self.position_mm

    def to_camera(self, points_mm: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> camera coordinates (N, 3), mm (z = depth)."""
        p = np.asarray(points_mm, dtype=float).reshape(-1, 3)
        return (p - self.position_mm) @ self.R_world_cam

    def project(self, points_mm: np.ndarray) -> np.ndarray:
        """World points (N, 3), mm -> image points (N, 2), pixels (with distortion)."""
        p = np.ascontiguousarray(np.asarray(points_mm, dtype=np.float64).reshape(-1, 3))
        if len(p) == 0:
            return np.zeros((0, 2))
        uv, _ = cv2.projectPoints(p, self.rvec, self.tvec, self.K, self.dist)
        return uv.reshape(-1, 2)

    def pixel_to_plane(self, uv: np.ndarray, z_mm: float = 0.0) -> np.ndarray:
        """Image points (N, 2), pixels -> world points (N, 3) on the plane z = z_mm (mm):
        undistort, then intersect the viewing ray with the plane."""
        q = np.ascontiguousarray(np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2))
        if len(q) == 0:
            return np.zeros((0, 3))
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
        n = cv2.undistortPoints(q, self.K, self.dist, None, None, None, crit).reshape(-1, 2)
        rays = np.column_stack([n, np.ones(len(n))]) @ self.R_world_cam.T
        t = (z_mm - self.position_mm[2]) / rays[:, 2]
        return self.position_mm + t[:, None] * rays

    def in_view(self, uv: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
        """Boolean (N,): image points at least `margin_px` inside the image border."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        return (
            (uv[:, 0] >= margin_px)
            & (uv[:, 0] <= self.width - 1 - margin_px)
            & (uv[:, 1] >= margin_px)
            & (uv[:, 1] <= self.height - 1 - margin_px)
        )
