"""The classical geometric controller (paper section 4.1, eq. 10-11): the baseline to beat.

Pixel -> table plane through a camera model, object frame, desired end-effector pose,
inverse kinematics -> joint angles. It needs the calibration the learner does without: with
the TRUE camera model and servo offsets it is the limit to compare with; with the nominal
ones it shows what calibration errors cost.

With the camera fixed above the table, eq. (10) T(w,o) = T(w,ee) T(ee,c) T(c,o) becomes
T_w_o = T_w_c T_c_o (T_w_c: the camera's calibrated pose; T_c_o: the object seen in the
image, from its blob's centroid and heading back-projected onto the plane of the part's
mid-height). Eq. (11), the desired end-effector pose, is T_w_ee = T_w_o T_o_g with T_o_g the
grasp frame in the object frame (A: its grasp point on the axis, tool pointing down; B: its
centre at place height). Inverse kinematics (elbow up, approach pitch -90) gives theta_d;
the commanded angles are theta_d + servo_offsets_deg (the servo calibration).

The camera model is any object with `pixel_to_plane(uv (N, 2), z_mm) -> (N, 3)`
(e.g. `empirobot.sim.camera_model.CameraModel`); blobs are `empirobot.vision.Blob`s (or
anything with kx, ky, heading_deg; B's hole is filled using its `mask` and `bbox` if present).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from empirobot.config import ArmGeometry, PartsConfig
from empirobot.errors import EmpirobotError
from empirobot.robot.kinematics import ik, tool_positions
from empirobot.robot.servo import angle_to_pulse, pulse_to_angle

APPROACH_PITCH_DEG = -90.0


def hammer_grasp_offset_mm(parts: PartsConfig) -> float:
    """Distance (mm) from part A's area centroid back to its grasp point, along its axis
    (positive: the grasp point lies toward the tail, the handle's free end)."""
    lh, wh = parts.a_handle_length_mm, parts.a_handle_width_mm
    lH, wH = parts.a_head_length_mm, parts.a_head_width_mm
    a1, a2 = lh * wh, lH * wH
    centroid_from_tail = (a1 * lh / 2 + a2 * (lh + lH / 2)) / (a1 + a2)
    return centroid_from_tail - parts.a_grasp_from_tail_mm


def _T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def _rz(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# tool frame of the arm (x = approach direction) pointing straight down, y kept horizontal
_R_TOOL_DOWN = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def filled_centroid(blob: Any) -> tuple[float, float]:
    """Centroid (u, v), pixels, of the blob's outer outline with its holes filled (B's
    frame: the centre of the square), from `mask` and `bbox`; (kx, ky) if there is no mask."""
    mask = getattr(blob, "mask", None)
    bbox = getattr(blob, "bbox", None)
    if mask is None or bbox is None:
        return float(blob.kx), float(blob.ky)
    import cv2

    m = np.ascontiguousarray(np.asarray(mask, dtype=np.uint8))
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(m)
    cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
    mo = cv2.moments(filled, binaryImage=True)
    if mo["m00"] == 0:
        return float(blob.kx), float(blob.ky)
    return float(bbox[0] + mo["m10"] / mo["m00"]), float(bbox[1] + mo["m01"] / mo["m00"])


class GeometricController:
    """Eq. (10)-(11) baseline: blobs of A and B -> commanded joint angles (4,), degrees.

    camera_model: object with `pixel_to_plane`; arm: the arm geometry; servo_offsets_deg
    (4,): commanded = IK angle + offset (zeros: the nominal servo calibration); parts: sizes.
    `heading_to_tail`: perceive's heading points to A's thinner end, the handle's tail.
    servos: the (nominal) servo calibrations; with them the commanded angles are chosen on
    the 1 us pulse grid (each joint +-1 us) to put the modelled tip nearest the target.
    refine: correct the centroid for the part's visible side walls (perspective) by
    predicting the silhouette of the part's 3-D outline through the camera model (needs
    `camera_model.project`); 0 iterations: plain back-projection at mid-height.
    """

    def __init__(
        self,
        camera_model: Any,
        arm: ArmGeometry,
        servo_offsets_deg: np.ndarray | None = None,
        parts: PartsConfig | None = None,
        *,
        servos: Any = None,
        refine: int = 3,
        heading_to_tail: bool = True,
    ) -> None:
        if not hasattr(camera_model, "pixel_to_plane"):
            raise TypeError("camera_model must have pixel_to_plane(uv, z_mm)")
        self.camera_model = camera_model
        self.arm = arm
        off = np.zeros(4) if servo_offsets_deg is None else np.asarray(servo_offsets_deg, float)
        if off.shape != (4,) or not np.all(np.isfinite(off)):
            raise ValueError(f"servo_offsets_deg must be 4 finite numbers, got {off}")
        self.servo_offsets_deg = off
        self.parts = parts if parts is not None else PartsConfig()
        self.heading_to_tail = heading_to_tail
        self.servos = None if servos is None else tuple(servos)
        if self.servos is not None and len(self.servos) != 4:
            raise ValueError(f"servos must hold 4 calibrations, got {len(self.servos)}")
        self.refine = int(refine) if hasattr(camera_model, "project") else 0
        self._shapes = None

    def _shape(self, name: str):  # -> PartShape (pure numpy geometry of the parts)
        if self._shapes is None:
            from empirobot.sim.parts import part_shapes

            self._shapes = part_shapes(self.parts)
        return self._shapes[name]

    def _silhouette_centroid(self, name: str, xy: np.ndarray, yaw: float) -> np.ndarray:
        """Predicted blob centroid (u, v) of part `name` with its frame origin at `xy`, from
        the projections of its bottom and top outlines (outer loop only: holes filled)."""
        import cv2

        shape = self._shape(name)
        c, s_ = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        loop = shape.loops[0] @ np.array([[c, s_], [-s_, c]]) + xy
        pts = [np.column_stack([loop, np.full(len(loop), z)]) for z in (0.0, shape.height)]
        uv = self.camera_model.project(np.vstack(pts))
        lo = np.floor(uv.min(0)) - 2
        size = (np.ceil(uv.max(0)) - lo + 3).astype(int)
        img = np.zeros((size[1], size[0]), np.uint8)
        q = np.rint((uv - lo) * 16).astype(np.int32)
        n = len(loop)
        polys = [q[:n], q[n:]]
        polys += [np.stack([q[i], q[(i + 1) % n], q[n + (i + 1) % n], q[n + i]]) for i in range(n)]
        for poly in polys:  # one call each: fillPoly fills overlaps of one call even-odd
            cv2.fillPoly(img, [poly], 255, lineType=cv2.LINE_AA, shift=4)
        m = cv2.moments(img)
        return np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]]) + lo

    def _refined_point(self, name: str, uv: np.ndarray, z: float, yaw: float,
                       origin_from_centroid: np.ndarray) -> np.ndarray:  # fmt: skip
        """World point (3,) of the part's area centroid at height z whose predicted
        silhouette centroid matches the measured `uv`."""
        p = self.camera_model.pixel_to_plane(uv[None], z)[0]
        for _ in range(self.refine):
            c, s_ = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
            origin = p[:2] + np.array([[c, -s_], [s_, c]]) @ origin_from_centroid
            pred = self._silhouette_centroid(name, origin, yaw)
            here = self.camera_model.project(p[None])[0]
            p = self.camera_model.pixel_to_plane((here + uv - pred)[None], z)[0]
        return p

    # ---- eq. (10): object pose in the world
    def object_pose_A(self, blob: Any) -> np.ndarray:
        """T_w_o (4, 4) of part A: origin at its area centroid (mid-height), x along its axis
        from tail to head, from the blob's centroid and heading."""
        h = float(getattr(blob, "heading_deg", float("nan")))
        if not math.isfinite(h):
            raise EmpirobotError("part A's blob has no heading (isotropic blob?)")
        z = self.parts.a_height_mm / 2.0
        u, v = float(blob.kx), float(blob.ky)
        step = 20.0  # pixels along the heading (image y down: clockwise on screen)
        uv = np.array([[u, v], [u + step * math.cos(math.radians(h)),
                                v + step * math.sin(math.radians(h))]])  # fmt: skip
        p = self.camera_model.pixel_to_plane(uv, z)
        d = p[1, :2] - p[0, :2]
        yaw = math.degrees(math.atan2(d[1], d[0])) + (180.0 if self.heading_to_tail else 0.0)
        off = np.array([-hammer_grasp_offset_mm(self.parts), 0.0])
        centre = self._refined_point("A", uv[0], z, yaw, off) if self.refine else p[0]
        return _T(_rz(yaw), centre)

    def object_pose_B(self, blob: Any) -> np.ndarray:
        """T_w_o (4, 4) of part B: origin at its centre (mid-height), axes of the world."""
        uv = np.array(filled_centroid(blob))
        z = self.parts.b_height_mm / 2.0
        if self.refine:
            return _T(np.eye(3), self._refined_point("B", uv, z, 0.0, np.zeros(2)))
        return _T(np.eye(3), self.camera_model.pixel_to_plane(uv[None], z)[0])

    # ---- eq. (11): desired end-effector pose
    def grasp_pose(self, blob_A: Any) -> np.ndarray:
        """T_w_ee (4, 4) desired for grasping A: T_w_o T_o_g (grasp point, tool down)."""
        T_w_o = self.object_pose_A(blob_A)
        T_o_g = _T(_R_TOOL_DOWN, np.array([-hammer_grasp_offset_mm(self.parts), 0.0, 0.0]))
        return T_w_o @ T_o_g

    def place_pose(self, blob_B: Any) -> np.ndarray:
        """T_w_ee (4, 4) desired for placing A on B: B's centre at place height, tool down."""
        p = self.parts
        T_w_o = self.object_pose_B(blob_B)
        dz = p.b_height_mm / 2.0 + p.a_height_mm / 2.0 + p.place_clearance_mm
        return T_w_o @ _T(_R_TOOL_DOWN, np.array([0.0, 0.0, dz]))

    # ---- inverse kinematics
    def joints_for(self, T_w_ee: np.ndarray) -> np.ndarray:
        """Commanded joints (4,), degrees, for a desired tool pose (position used, approach
        pitch -90); UnreachableError with the reason if out of reach or limits."""
        target = T_w_ee[:3, 3]
        q = ik(target, APPROACH_PITCH_DEG, self.arm)
        if self.servos is None:
            return q + self.servo_offsets_deg
        return self._on_pulse_grid(q, target)

    def _on_pulse_grid(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Commanded angles on the servos' 1 us grid whose modelled tip is nearest `target`."""
        cals = self.servos
        base = np.array(
            [angle_to_pulse(a + o, c) for a, o, c in
             zip(q, self.servo_offsets_deg, cals, strict=True)]
        )  # fmt: skip
        steps = np.array(np.meshgrid(*[[-1, 0, 1]] * 4, indexing="ij")).reshape(4, -1).T
        cands = base + steps
        k, sg, o, cn = (np.array([getattr(c, n) for c in cals], dtype=float)
                        for n in ("us_per_deg", "sign", "offset_deg", "centre_us"))  # fmt: skip
        cmd = (cands - cn) / (sg * k) - o
        err = np.linalg.norm(
            tool_positions(cmd - self.servo_offsets_deg, self.arm) - target, axis=1
        )
        lim = np.asarray(self.arm.limits_deg, dtype=float)
        err[~np.all((cmd >= lim[:, 0]) & (cmd <= lim[:, 1]), axis=1)] = np.inf
        best = cands[int(np.argmin(err))]
        return np.array([pulse_to_angle(p, c) for p, c in zip(best, cals, strict=True)])

    def grasp_joints(self, blob_A: Any) -> np.ndarray:
        """Commanded joints (4,), degrees, that grasp A as seen in its blob."""
        return self.joints_for(self.grasp_pose(blob_A))

    def place_joints(self, blob_B: Any) -> np.ndarray:
        """Commanded joints (4,), degrees, that put the held A on B as seen in its blob."""
        return self.joints_for(self.place_pose(blob_B))
