"""Servo model: angle <-> pulse (1 us resolution, 500..2500 us)."""

import numpy as np
import pytest

from empirobot.config import GripperCalibration, ServoCalibration
from empirobot.robot.servo import (
    PulseRangeError,
    angle_to_pulse,
    gripper_pulse,
    joints_to_pulses,
    pulse_to_angle,
    pulses_to_joints,
)


def test_reference_values() -> None:
    cal = ServoCalibration(channel=0)  # 2000 us over 180 deg
    assert angle_to_pulse(0.0, cal) == 1500
    assert angle_to_pulse(90.0, cal) == 2500
    assert angle_to_pulse(-90.0, cal) == 500
    assert angle_to_pulse(0.05, cal) == 1501  # 0.555 us rounds up
    neg = ServoCalibration(channel=1, sign=-1, offset_deg=2.0, us_per_deg=10.0)
    assert angle_to_pulse(10.0, neg) == 1500 - 120
    assert pulse_to_angle(1380, neg) == pytest.approx(10.0)


def test_round_trip_within_half_a_microsecond() -> None:
    cal = ServoCalibration(channel=0, centre_us=1490.0, us_per_deg=10.3, sign=-1, offset_deg=1.7)
    for a in np.linspace(-80, 80, 101):
        back = pulse_to_angle(angle_to_pulse(a, cal), cal)
        assert abs(back - a) <= 0.5 / 10.3 + 1e-12


def test_out_of_range_refused() -> None:
    cal = ServoCalibration(channel=3, offset_deg=5.0)
    with pytest.raises(PulseRangeError, match="channel 3"):
        angle_to_pulse(89.0, cal)
    cals = [ServoCalibration(channel=i) for i in range(4)]
    with pytest.raises(PulseRangeError, match="elbow"):
        joints_to_pulses(np.array([0.0, 0.0, 100.0, 0.0]), cals)
    with pytest.raises(ValueError, match="finite"):
        angle_to_pulse(float("nan"), cal)


def test_vector_forms() -> None:
    cals = [ServoCalibration(channel=i) for i in range(4)]
    p = joints_to_pulses(np.array([0.0, 9.0, -9.0, 45.0]), cals)
    assert p.dtype.kind == "i"
    assert p.tolist() == [1500, 1600, 1400, 2000]
    np.testing.assert_allclose(pulses_to_joints(p, cals), [0.0, 9.0, -9.0, 45.0])
    with pytest.raises(ValueError, match="shape"):
        joints_to_pulses(np.zeros(3), cals)
    g = GripperCalibration(channel=4, open_us=1100, closed_us=1900)
    assert (gripper_pulse(True, g), gripper_pulse(False, g)) == (1900, 1100)
