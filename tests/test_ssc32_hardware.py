"""Opt-in tests on a real SSC-32 with the arm attached: pytest --serial-port /dev/ttyUSB0.

They move the arm only near its home pose (check_arm's 5 degree base step); clear the table.
"""

import numpy as np
import pytest

from empirobot.robot.check import check_arm
from empirobot.robot.ssc32 import SSC32Arm

pytestmark = pytest.mark.hardware


@pytest.fixture
def port(request: pytest.FixtureRequest) -> str:
    return request.config.getoption("--serial-port")


def test_real_board_answers_version(port: str) -> None:
    with SSC32Arm(port=port) as arm:
        assert arm.version_ and arm.version_.startswith("SSC")
        pulses = arm.read_pulses()
        assert all(p == 0 or 500 <= p <= 2500 for p in pulses.values())


def test_real_arm_conformance(port: str) -> None:
    check_arm(SSC32Arm(port=port))


def test_real_arm_reaches_commanded_pulses(port: str) -> None:
    with SSC32Arm(port=port) as arm:
        arm.home()
        q = arm.joints()
        q[0] += 5.0 if q[0] < 0 else -5.0
        arm.move(q, seconds=1.0)
        got = arm.read_pulses()
        want = arm.pulses()
        for ch, w in zip(arm.channels, want, strict=True):
            assert abs(got[ch] - w) <= 10  # QP has 10 us resolution
        arm.home()
        np.testing.assert_allclose(arm.joints(), arm.home_deg)
