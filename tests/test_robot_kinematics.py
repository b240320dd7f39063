"""Kinematics: hand-derived FK at a few poses, ik(fk(q)) == q, unreachable targets refused."""

import math

import numpy as np
import pytest

from empirobot.config import ArmGeometry
from empirobot.robot.kinematics import (
    JointLimitError,
    UnreachableError,
    check_limits,
    fk,
    ik,
    joint_positions,
    tool_pitch_deg,
    tool_positions,
    within_limits,
)

G = ArmGeometry.al5d()


def test_fk_zero_pose_by_hand() -> None:
    # zero pose: upper arm straight up, forearm and tool horizontal along +x
    T = fk(np.zeros(4), G)
    expected = np.eye(4)
    expected[:3, 3] = [G.forearm_mm + G.tool_mm, 0.0, G.base_mm + G.upper_arm_mm]
    np.testing.assert_allclose(T, expected, atol=1e-9)


def test_fk_base_yaw_90_by_hand() -> None:
    # base turned +90 deg: the arm points along +y; the tool x axis is world +y
    T = fk(np.array([90.0, 0.0, 0.0, 0.0]), G)
    np.testing.assert_allclose(
        T[:3, 3], [0.0, G.forearm_mm + G.tool_mm, G.base_mm + G.upper_arm_mm], atol=1e-9
    )
    np.testing.assert_allclose(T[:3, 0], [0.0, 1.0, 0.0], atol=1e-12)


def test_fk_pointing_down_by_hand() -> None:
    # shoulder 0, elbow 0, wrist +90: tool points straight down (x_tool = -z)
    T = fk(np.array([0.0, 0.0, 0.0, 90.0]), G)
    np.testing.assert_allclose(T[:3, 0], [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(
        T[:3, 3], [G.forearm_mm, 0.0, G.base_mm + G.upper_arm_mm - G.tool_mm], atol=1e-9
    )
    assert tool_pitch_deg([0, 0, 0, 90]) == -90.0


def test_fk_shoulder_forward_by_hand() -> None:
    # shoulder +30: elbow at base + L1 (sin30, 0, cos30); forearm perpendicular, pitched -30
    q = np.array([0.0, 30.0, 0.0, 0.0])
    P = joint_positions(q, G)
    s, c = math.sin(math.radians(30)), math.cos(math.radians(30))
    np.testing.assert_allclose(P[2], [G.upper_arm_mm * s, 0, G.base_mm + G.upper_arm_mm * c])
    np.testing.assert_allclose(P[3], P[2] + G.forearm_mm * np.array([c, 0, -s]), atol=1e-9)
    assert P.shape == (5, 3)


@pytest.mark.parametrize("geom", [ArmGeometry.al5d(), ArmGeometry.lynx6()])
def test_ik_of_fk_is_identity_over_reachable_set(geom: ArmGeometry) -> None:
    rng = np.random.default_rng(0)
    n_ok = 0
    for _ in range(600):
        q = rng.uniform(-89.0, 89.0, size=4)
        T = fk(q, geom)
        pitch = tool_pitch_deg(q)
        try:
            q2 = ik(T[:3, 3], pitch, geom)
        except UnreachableError:
            continue  # the other (elbow-down) branch or outside the limits
        n_ok += 1
        np.testing.assert_allclose(fk(q2, geom)[:3, 3], T[:3, 3], atol=1e-6)
        # elbow-up branch: same joints when q itself is elbow-up (elbow above wrist line)
        if q[2] > -90 + 1 and _elbow_up(q, geom):
            np.testing.assert_allclose(q2, q, atol=1e-6)
    assert n_ok > 100


def _elbow_up(q: np.ndarray, geom: ArmGeometry) -> bool:
    # forearm bends down from the upper arm's direction: bend = th3 + 90 > 0
    return q[2] + 90.0 > 1e-6


def test_ik_vertical_grasp_example() -> None:
    q = ik([200.0, -40.0, 4.0], -90.0, G)
    np.testing.assert_allclose(fk(q, G)[:3, 3], [200.0, -40.0, 4.0], atol=1e-9)
    assert tool_pitch_deg(q) == pytest.approx(-90.0)
    assert within_limits(q, G)


def test_ik_refuses_with_reason() -> None:
    with pytest.raises(UnreachableError, match="reach"):
        ik([600.0, 0.0, 0.0], -90.0, G)
    with pytest.raises(UnreachableError, match="base"):
        ik([-200.0, 10.0, 10.0], -90.0, G)  # behind the robot: base yaw beyond 90
    with pytest.raises(ValueError, match="3 finite"):
        ik([1.0, 2.0], -90.0, G)


def test_check_limits_names_joint() -> None:
    check_limits(np.zeros(4), G)
    with pytest.raises(JointLimitError, match="elbow"):
        check_limits(np.array([0.0, 0.0, 95.0, 0.0]), G)
    with pytest.raises(ValueError, match="shape"):
        fk(np.zeros(3), G)


def test_tool_positions_matches_fk() -> None:
    Q = np.random.default_rng(1).uniform(-90, 90, size=(50, 4))
    expected = np.array([fk(q, G)[:3, 3] for q in Q])
    np.testing.assert_allclose(tool_positions(Q, G), expected, atol=1e-9)
