"""Camera model and renderer: projection reference values, sub-pixel accuracy, lighting, noise."""

import numpy as np
import pytest

from empirobot.config import CameraConfig, CellConfig, SimConfig
from empirobot.sim import SimCell
from empirobot.sim.camera_model import CameraModel
from empirobot.sim.parts import PartPose
from empirobot.vision.perceive import perceive


def test_pinhole_reference_values() -> None:
    cam = CameraModel.from_config(CameraConfig(distortion=(0.0,) * 5))
    # the point straight below the camera lands on the principal point
    np.testing.assert_allclose(cam.project(np.array([[190.0, 0.0, 0.0]])), [[319.5, 239.5]])
    # 10 mm toward world -y (robot's right) at depth 500 mm: +f*10/500 = +23 px in image x
    np.testing.assert_allclose(cam.project(np.array([[190.0, -10.0, 0.0]])), [[342.5, 239.5]])
    # 10 mm toward world +x (away from the robot): image y decreases (up)
    np.testing.assert_allclose(cam.project(np.array([[200.0, 0.0, 0.0]])), [[319.5, 216.5]])


def test_back_projection_round_trip_with_distortion() -> None:
    cam = CameraModel.perturbed(CameraConfig(), SimConfig(), seed=3)
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(100, 280, 50), rng.uniform(-130, 130, 50), np.full(50, 7.0)])
    back = cam.pixel_to_plane(cam.project(pts), 7.0)
    np.testing.assert_allclose(back, pts, atol=1e-6)


def _quiet_cell() -> SimCell:
    return SimCell(CellConfig(sim=SimConfig(noise_sigma=0.0)), seed=0)


def _darkness_centroid(cell: SimCell, img: np.ndarray, box: tuple) -> np.ndarray:
    x0, y0, x1, y1 = box
    table = cell._w.renderer._table[y0:y1, x0:x1].astype(float).mean(axis=2)
    w = np.clip(table - img[y0:y1, x0:x1].astype(float).mean(axis=2), 0, None)
    v, u = np.mgrid[y0:y1, x0:x1]
    return np.array([(w * u).sum(), (w * v).sum()]) / w.sum()


def test_sub_pixel_shift_of_part() -> None:
    # anti-aliased drawing: moving A by 0.1 mm moves its (grey-weighted) image by ~0.23 px
    cell = _quiet_cell()
    got = []
    for dy in (0.0, -0.1, -0.2):
        cell.reset(poses={"A": PartPose(200.0, 40.0 + dy, 107.0), "B": (200.0, -60.0)})
        img = cell.camera.capture()
        b = perceive(img, min_area=50).blobs[1].bbox
        got.append(_darkness_centroid(cell, img, (b[0] - 60, b[1] - 60, b[0] + b[2] + 60,
                                                  b[1] + b[3] + 60)))  # fmt: skip
    expected = cell.truth.camera.project(np.array([[200.0, 40.0, 4.0], [200.0, 39.9, 4.0]]))
    step = expected[1] - expected[0]
    assert 0.15 < step[0] < 0.35
    np.testing.assert_allclose(np.diff(np.array(got), axis=0), [step, step], atol=0.03)


def test_lighting_gradient_and_seeded_noise() -> None:
    cell = SimCell(seed=0)
    cell.reset(poses={"A": (230.0, 60.0, 90.0), "B": (230.0, -60.0)})
    f1 = cell.camera.capture().astype(float)
    f2 = cell.camera.capture().astype(float)
    grey = f1.mean(axis=2)
    assert grey[5:20, 5:20].mean() < grey[400:420, 300:340].mean() - 5  # vignetting
    d = (f1 - f2)[400:470, 100:200]
    assert d.std() == pytest.approx(np.sqrt(2) * cell.config.sim.noise_sigma, rel=0.25)


def test_orientation_features_in_range() -> None:
    cell = SimCell(seed=1)
    for seed in range(15):
        cell.reset(seed)
        a = perceive(cell.camera.capture(), min_area=50).blobs[1]
        yaw = cell.truth.poses["A"].yaw_deg - 90.0  # within +-75 degrees
        assert abs(a.theta_deg) < 80 and abs(a.heading_deg) < 80
        # the image is a (non-mirrored) view from above: a counter-clockwise world yaw is
        # counter-clockwise on screen, i.e. a negative angle with image y pointing down
        assert a.heading_deg == pytest.approx(-yaw, abs=3.0)
