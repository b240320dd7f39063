"""The SSC-32 protocol as pure functions, and the fake board that speaks it."""

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from empirobot.errors import EmpirobotError
from empirobot.robot import ssc32
from empirobot.robot.ssc32_emulator import FakeSSC32


def test_move_command_bytes() -> None:
    # The SSC-32 manual's example form: "#5P1600#10P750T2500<cr>".
    assert ssc32.move_command({10: 750, 5: 1600}, time_ms=2500) == b"#5P1600#10P750T2500\r"
    assert ssc32.move_command({0: 1500}, speeds={0: 500}) == b"#0P1500S500\r"
    assert ssc32.move_command({3: 500}) == b"#3P500\r"


@pytest.mark.parametrize(
    ("pulses", "kw", "match"),
    [
        ({}, {}, "at least one"),
        ({0: 499}, {}, "outside the SSC-32 range"),
        ({0: 2501}, {}, "outside the SSC-32 range"),
        ({32: 1500}, {}, "channel"),
        ({-1: 1500}, {}, "channel"),
        ({0: 1500.5}, {}, "whole number"),
        ({0: 1500}, {"time_ms": 70000}, "move time"),
        ({0: 1500}, {"speeds": {1: 100}}, "without a pulse"),
        ({0: 1500}, {"speeds": {0: 0}}, "speed"),
    ],
)
def test_move_command_rejects(pulses, kw, match) -> None:
    with pytest.raises(ValueError, match=match):
        ssc32.move_command(pulses, **kw)


def test_simple_commands() -> None:
    assert ssc32.query_movement_command() == b"Q\r"
    assert ssc32.query_pulse_command([0, 4]) == b"QP 0 QP 4\r"
    assert ssc32.version_command() == b"VER\r"
    assert ssc32.stop_command([1, 2]) == b"STOP 1\rSTOP 2\r"
    with pytest.raises(ValueError):
        ssc32.stop_command([])


def test_parse_movement_reply() -> None:
    assert ssc32.parse_movement_reply(b"+") is True
    assert ssc32.parse_movement_reply(b".") is False
    with pytest.raises(ssc32.SSC32TimeoutError, match="did not answer"):
        ssc32.parse_movement_reply(b"")
    with pytest.raises(ssc32.SSC32ReplyError, match="baud rate"):
        ssc32.parse_movement_reply(b"\xf4")


def test_parse_pulse_reply() -> None:
    assert ssc32.parse_pulse_reply(bytes([150, 0, 250]), [0, 1, 2]) == {0: 1500, 1: 0, 2: 2500}
    with pytest.raises(ssc32.SSC32ReplyError, match="2 channel"):
        ssc32.parse_pulse_reply(bytes([150]), [0, 1])
    with pytest.raises(ssc32.SSC32ReplyError, match="outside"):
        ssc32.parse_pulse_reply(bytes([255]), [0])
    with pytest.raises(ssc32.SSC32TimeoutError):
        ssc32.parse_pulse_reply(b"", [0])


def test_parse_version_reply() -> None:
    assert ssc32.parse_version_reply(b"SSC32-V2.50USB\r") == "SSC32-V2.50USB"
    with pytest.raises(ssc32.SSC32ReplyError):
        ssc32.parse_version_reply(b"\xff\x00\r")
    with pytest.raises(EmpirobotError):
        ssc32.parse_version_reply(b"\r")


def test_move_duration_stretches_fast_moves() -> None:
    vmax = np.full(4, 90.0)
    # 45 deg at 90 deg/s needs 0.5 s: a 0.1 s request is stretched, a 2 s one is kept.
    assert ssc32.move_duration_s(np.zeros(4), [45, 0, 0, 0], 0.1, vmax) == pytest.approx(0.5)
    assert ssc32.move_duration_s(np.zeros(4), [45, 0, 0, 0], 2.0, vmax) == pytest.approx(2.0)
    assert ssc32.move_duration_s(np.zeros(4), np.zeros(4), 0.0, vmax) == 0.0
    with pytest.raises(ValueError):
        ssc32.move_duration_s(np.zeros(4), np.zeros(4), -1.0, vmax)


def test_fake_board_move_takes_commanded_time() -> None:
    now = [0.0]
    board = FakeSSC32(clock=lambda: now[0])
    assert board.feed(b"VER\r") == b"SSC32-V2.50USB\r"
    assert board.feed(b"QP 0\r") == bytes([0])  # off at power-up
    board.feed(b"#0P1500\r")  # first move jumps
    assert board.feed(b"Q\r") == b"."
    board.feed(b"#0P2000#1P1000T1000\r")
    now[0] = 0.5
    assert board.feed(b"Q\r") == b"+"
    assert board.feed(b"QP 0 QP 1\r") == bytes([175, 100])  # ch 0 half way; ch 1 jumped
    now[0] = 1.0
    assert board.feed(b"Q\r") == b"."
    assert board.pulse(0) == 2000


def test_fake_board_speed_and_stop() -> None:
    now = [0.0]
    board = FakeSSC32(clock=lambda: now[0])
    board.feed(b"#0P1000\r")
    board.feed(b"#0P2000S500T100\r")  # 1000 us at 500 us/s: 2 s, longer than T
    now[0] = 1.0
    assert board.feed(b"Q\r") == b"+"
    board.feed(b"STOP 0\r")
    assert board.feed(b"Q\r") == b"."
    now[0] = 5.0
    assert board.pulse(0) == 1500
    assert board.stops == [0]


def test_fake_board_modes() -> None:
    assert FakeSSC32("dead").feed(b"VER\rQ\r") == b""
    garbled = FakeSSC32("garbled").feed(b"Q\r")
    assert garbled not in (b".", b"+") and len(garbled) > 0
    with pytest.raises(ValueError, match="mode"):
        FakeSSC32("sleepy")


def test_fake_board_over_pty_with_pyserial() -> None:
    serial = pytest.importorskip("serial")
    with FakeSSC32() as board:
        path = board.serve_pty()
        port = serial.serial_for_url(path, baudrate=9600, timeout=1.0)
        try:
            port.write(b"VER\r")
            assert port.read_until(b"\r") == b"SSC32-V2.50USB\r"
            port.write(b"#2P1234\rQP 2\r")
            assert port.read(1) == bytes([123])
        finally:
            port.close()
        deadline = time.monotonic() + 1.0
        while "QP 2" not in board.lines and time.monotonic() < deadline:
            time.sleep(0.01)
        assert board.lines[-1] == "QP 2"


@given(
    st.dictionaries(st.integers(0, 31), st.integers(500, 2500), min_size=1, max_size=8),
    st.one_of(st.none(), st.integers(0, 65535)),
)
@settings(max_examples=60, deadline=None)
def test_any_valid_move_round_trips_through_the_board(pulses, time_ms) -> None:
    board = FakeSSC32(clock=lambda: 0.0)
    board.feed(ssc32.move_command(pulses, time_ms=time_ms))  # first moves jump
    chans = sorted(pulses)
    reply = board.feed(ssc32.query_pulse_command(chans))
    got = ssc32.parse_pulse_reply(reply, chans)
    assert got == {c: (pulses[c] // 10) * 10 for c in chans}
    assert ssc32.parse_movement_reply(board.feed(ssc32.query_movement_command())) is False
