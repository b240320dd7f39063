"""Geometric baseline (eq. 10-11): true calibration -> grasp-point error < 0.5 mm."""

from types import SimpleNamespace

import numpy as np
import pytest

from empirobot.config import PartsConfig
from empirobot.control.geometric import GeometricController, hammer_grasp_offset_mm
from empirobot.errors import EmpirobotError
from empirobot.robot.kinematics import UnreachableError
from empirobot.sim import SimCell
from empirobot.sim.parts import part_shapes
from empirobot.vision.perceive import perceive


def _blobs(cell: SimCell):
    blobs = perceive(cell.camera.capture(), min_area=50).blobs
    assert len(blobs) == 2
    return blobs[1], blobs[0]  # A (small), B (large frame)


def test_grasp_offset_matches_polygon_centroid() -> None:
    parts = PartsConfig()
    assert hammer_grasp_offset_mm(parts) == pytest.approx(part_shapes(parts)["A"].centroid[0])
    assert hammer_grasp_offset_mm(parts) > 1.0  # the grasp point is off the centroid


def test_true_calibration_error_below_half_a_millimetre() -> None:
    cell = SimCell(seed=0)
    geo = GeometricController(
        cell.truth.camera, cell.config.arm, cell.truth.servo_offsets_deg, cell.config.parts
    )
    grasp, place = [], []
    for seed in range(12):
        cell.reset(seed)
        a, b = _blobs(cell)
        grasp.append(cell.truth.tool_error_mm(geo.grasp_joints(a), "grasp"))
        place.append(cell.truth.tool_error_mm(geo.place_joints(b), "place"))
    assert max(grasp) < 0.5, grasp
    assert max(place) < 0.6, place


def test_pulse_grid_option() -> None:
    cell = SimCell(seed=1)
    geo = GeometricController(
        cell.truth.camera,
        cell.config.arm,
        cell.truth.servo_offsets_deg,
        cell.config.parts,
        servos=cell.config.servo_list(),
    )
    a, _ = _blobs(cell)
    q = geo.grasp_joints(a)
    # on the 1 us grid of the nominal calibration: the SSC-32 sends exactly these angles
    k = cell.config.servos["base"].us_per_deg
    np.testing.assert_allclose(np.round(q * k), q * k, atol=1e-6)
    assert cell.truth.tool_error_mm(q, "grasp") < 0.5


def test_true_calibration_assembles() -> None:
    cell = SimCell(seed=2)
    geo = GeometricController(
        cell.truth.camera, cell.config.arm, cell.truth.servo_offsets_deg, cell.config.parts
    )
    a, b = _blobs(cell)
    cell.arm.move(geo.grasp_joints(a))
    cell.arm.grip(True)
    assert cell.truth.holding
    cell.arm.move(geo.place_joints(b))
    cell.arm.home()
    assert cell.truth.assembled()


def test_nominal_calibration_costs_accuracy() -> None:
    cell = SimCell(seed=0)
    nominal = GeometricController(cell.nominal_camera, cell.config.arm, None, cell.config.parts)
    errs = []
    for seed in range(5):
        cell.reset(seed)
        a, _ = _blobs(cell)
        errs.append(cell.truth.tool_error_mm(nominal.grasp_joints(a), "grasp"))
    assert np.median(errs) > 1.0


def test_no_heading_and_unreachable_refused() -> None:
    cell = SimCell(seed=0)
    geo = GeometricController(cell.truth.camera, cell.config.arm)
    blob = SimpleNamespace(kx=320.0, ky=240.0, heading_deg=float("nan"))
    with pytest.raises(EmpirobotError, match="heading"):
        geo.grasp_joints(blob)
    far = GeometricController(cell.truth.camera, cell.config.arm, refine=0)
    far_blob = SimpleNamespace(kx=320.0, ky=240.0, heading_deg=0.0)
    far.camera_model = SimpleNamespace(
        pixel_to_plane=lambda uv, z: np.tile([900.0, 0.0, z], (len(uv), 1))
    )
    with pytest.raises(UnreachableError, match="reach"):
        far.grasp_joints(far_blob)
    with pytest.raises(TypeError, match="pixel_to_plane"):
        GeometricController(object(), cell.config.arm)
