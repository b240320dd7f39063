"""SSC32Arm against the fake board: conformance, speed limit, refusals, slow/dead/garbled."""

import time
from dataclasses import replace

import numpy as np
import pytest

from empirobot.config import CellConfig, ServoCalibration
from empirobot.errors import EmpirobotError
from empirobot.robot import ssc32
from empirobot.robot.check import check_arm
from empirobot.robot.interfaces import Arm
from empirobot.robot.ssc32 import SSC32Arm, SSC32Error, SSC32ReplyError, SSC32TimeoutError
from empirobot.robot.ssc32_emulator import FakeSSC32

FAST = {"home_seconds": 0.2, "gripper_seconds": 0.1, "reply_timeout_s": 0.2}


def _arm(board: FakeSSC32, **kw) -> SSC32Arm:
    return SSC32Arm(port=board.connection(), **{**FAST, **kw})


def test_check_arm_in_process() -> None:
    board = FakeSSC32(time_scale=0.2)
    arm = _arm(board)
    assert isinstance(arm, Arm)
    check_arm(arm)
    assert not arm.is_open
    # close() stopped every channel the arm uses (4 joints + gripper)
    assert board.lines[-5:] == [f"STOP {c}" for c in (0, 1, 2, 3, 4)]


def test_check_arm_over_pty_with_pyserial() -> None:
    pytest.importorskip("serial")
    with FakeSSC32(time_scale=0.2) as board:
        path = board.serve_pty()
        arm = SSC32Arm(port=path, baud=115200, **FAST)
        check_arm(arm)
        assert "VER" in board.lines
        home = [ln for ln in board.lines if ln.startswith("#0P")]
        # home (base 90 deg) is pulse 1500 + 90 * 2000/180 = 2500 us on channel 0
        assert home[0].startswith("#0P2500#1P")


def test_constructor_stores_only() -> None:
    arm = SSC32Arm(port="/dev/no-such-ssc32")  # nothing opened, nothing raised
    assert not arm.is_open
    with pytest.raises(SSC32Error, match="cannot open serial port /dev/no-such-ssc32"):
        arm.open()
    with pytest.raises(SSC32Error, match="not open"):
        arm.move(np.zeros(4))
    with pytest.raises(ValueError, match="baud"):
        SSC32Arm(port="x", baud=57600)
    with pytest.raises(TypeError, match="CellConfig"):
        SSC32Arm({"arm": 1}, port="x")


def test_loopback_port_is_not_an_ssc32() -> None:
    pytest.importorskip("serial")
    # loop:// echoes what is written: the QP bytes come back as text, which is garbled.
    with pytest.raises(SSC32ReplyError, match="loop://"):
        SSC32Arm(port="loop://").open()


def test_joints_read_from_board_at_open() -> None:
    board = FakeSSC32()
    board.feed(b"#0P1500#1P1611#2P1390#3P1500#4P1200\r")
    with _arm(board) as arm:
        # QP has 10 us resolution: 1610 us -> (1610 - 1500) / (2000 / 180) = 9.9 deg
        np.testing.assert_allclose(arm.joints(), [0.0, 9.9, -9.9, 0.0], atol=1e-9)


def test_speed_limit_stretches_fast_moves() -> None:
    board = FakeSSC32(time_scale=0.1)
    with _arm(board, max_speed_deg_s=90.0) as arm:
        arm.home()
        q = arm.joints()
        q[0] -= 45.0
        arm.move(q, seconds=0.1)  # 45 deg at <= 90 deg/s takes >= 0.5 s
        assert [ln for ln in board.lines if ln.startswith("#")][-1].endswith("T500")
        np.testing.assert_allclose(arm.joints(), q)
        assert arm.pulses()[0] == 2000
        assert board.pulse(0) == 2000
        arm.move(q + np.array([0, 0, 0, 10.0]), seconds=2.0)  # slow enough: kept
        assert [ln for ln in board.lines if ln.startswith("#")][-1].endswith("T2000")


def test_refused_before_anything_is_sent() -> None:
    board = FakeSSC32(time_scale=0.1)
    with _arm(board) as arm:
        arm.home()
        n = len(board.lines)
        q = arm.joints()
        with pytest.raises(SSC32Error, match=r"elbow target 95\.00 deg is outside its limits"):
            arm.move([q[0], q[1], 95.0, q[3]])
        with pytest.raises(ValueError, match="shape"):
            arm.move([0.0, 0.0])
        with pytest.raises(ValueError, match="finite"):
            arm.move([0.0, np.inf, 0.0, 0.0])
        with pytest.raises(ValueError, match="seconds"):
            arm.move(q, seconds=-1)
        assert len(board.lines) == n
        np.testing.assert_allclose(arm.joints(), q)

    # a gain so large that 80 deg (inside the limits) needs more than 2500 us
    cfg = CellConfig()
    servos = dict(cfg.servos)
    servos["wrist"] = ServoCalibration(channel=3, us_per_deg=15.0)
    board = FakeSSC32(time_scale=0.1)
    with _arm(board, config=cfg.with_servos(servos)) as arm:
        arm.home()
        n = len(board.lines)
        with pytest.raises(EmpirobotError, match=r"wrist.*2700 us, outside 500\.\.2500"):
            arm.move([*arm.joints()[:3], 80.0])
        assert len(board.lines) == n


def test_slow_board_is_waited_for() -> None:
    board = FakeSSC32("slow", slow_factor=3.0, reply_delay_s=0.01)
    with _arm(board) as arm:
        arm.home()
        q = arm.joints()
        q[3] = 5.0
        t0 = time.monotonic()
        arm.move(q, seconds=0.2)  # the board takes 0.6 s; the timeout is 2 * 0.2 + 1 s
        waited = time.monotonic() - t0
        assert waited >= 0.55
        assert not board.moving()
        assert board.stops == []


def test_too_slow_board_times_out_and_stops() -> None:
    board = FakeSSC32("slow", slow_factor=20.0, reply_delay_s=0.0)
    with _arm(board, timeout_margin_s=0.2) as arm:
        arm.home()
        q = arm.joints()
        q[3] = 5.0
        with pytest.raises(SSC32TimeoutError, match=r"did not finish.*All servos stopped"):
            arm.move(q, seconds=0.1)
        assert set(board.stops) >= {0, 1, 2, 3, 4}
        assert not board.moving()  # STOP froze the servos mid-way


def test_dead_board() -> None:
    board = FakeSSC32("dead")
    with pytest.raises(SSC32TimeoutError, match="did not answer the version query"):
        _arm(board).open()
    assert board.lines[-5:] == [f"STOP {c}" for c in (0, 1, 2, 3, 4)]
    # a board that dies after connecting: the move's first Q times out, STOP is sent
    board = FakeSSC32(time_scale=0.1)
    arm = _arm(board).open()
    arm.home()
    board.mode = "dead"
    with pytest.raises(SSC32TimeoutError, match=r"movement query.*powered"):
        arm.move(arm.joints() - [10, 0, 0, 0], seconds=0.1)
    assert board.lines[-5:] == [f"STOP {c}" for c in (0, 1, 2, 3, 4)]
    arm.close()
    arm.close()


def test_garbled_reply_stops_and_raises() -> None:
    with pytest.raises(SSC32ReplyError, match="VER"):
        _arm(FakeSSC32("garbled")).open()
    board = FakeSSC32(time_scale=0.1)
    with _arm(board) as arm:
        arm.home()
        board.mode = "garbled"
        with pytest.raises(SSC32ReplyError, match=r"movement query Q.*all servos stopped"):
            arm.grip(True)
        assert board.lines[-5:] == [f"STOP {c}" for c in (0, 1, 2, 3, 4)]


def test_ctrl_c_during_a_move_stops_the_arm(monkeypatch: pytest.MonkeyPatch) -> None:
    board = FakeSSC32()
    arm = _arm(board).open()
    arm.home()

    def interrupt(_s: float) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(ssc32.time, "sleep", interrupt)
    with pytest.raises(KeyboardInterrupt):
        arm.move(arm.joints() - [30, 0, 0, 0], seconds=1.0)
    assert board.lines[-5:] == [f"STOP {c}" for c in (0, 1, 2, 3, 4)]
    assert board.pulse(0) > 2400  # stopped near where it started, not at 2167 us
    arm.close()


def test_gripper_pulses_from_config() -> None:
    cfg = replace(CellConfig(), gripper=replace(CellConfig().gripper, channel=7, closed_us=1900))
    board = FakeSSC32(time_scale=0.1)
    with _arm(board, config=cfg) as arm:
        arm.grip(True)
        assert board.pulse(7) == 1900 and arm.gripper_closed is True
        arm.grip(False)
        assert board.pulse(7) == 1200 and arm.gripper_closed is False


def test_missing_pyserial_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "serial", None)  # import serial -> ImportError
    with pytest.raises(SSC32Error, match=r"pip install empirobot\[arm\]"):
        SSC32Arm(port="/dev/ttyUSB0").open()
