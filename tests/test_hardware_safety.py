"""Safety on the fake board (a real pty): limits on every path to the board, SIGTERM and
SIGHUP stop the arm like Ctrl-C, a board lost mid-move is one clear error, timing
parameters validated. Each test fails on a command outside the limits or a traceback."""

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest

from empirobot.config import default_cell_config
from waiting import eventually

pytest.importorskip("serial")

from empirobot.robot.ssc32 import SSC32Arm, SSC32LimitError, SSC32LostError
from empirobot.robot.ssc32_emulator import FakeSSC32


def _narrow_base():
    cfg = default_cell_config()
    lim = ((-30.0, 30.0), *cfg.arm.limits_deg[1:])
    return replace(cfg, arm=replace(cfg.arm, limits_deg=lim, home_deg=(0.0, -10.0, -20.0, 0.0)))


def test_move_pulses_keeps_to_the_limits() -> None:
    cfg = _narrow_base()
    with FakeSSC32(time_scale=0.02) as board:
        port = board.serve_pty()
        with SSC32Arm(cfg, port=port) as arm:
            arm.home()
            assert arm.pulse_window(0) == (1167, 1833)  # [-30, 30] deg at 11.1 us/deg
            sent = len(board.lines)
            for pulses in ({0: 611}, {0: 1834}, {0: 1500, 1: 2600}, {7: 1500}, {4: 2300}):
                with pytest.raises((SSC32LimitError, ValueError)):
                    arm.move_pulses(pulses, seconds=0.1)
            assert eventually(lambda: len(board.lines) >= sent)
            assert board.lines[sent:] == []  # refused before anything was sent
            arm.move_pulses({0: 1833}, seconds=0.1)  # the window's edge is allowed
            arm.move_pulses({0: 2000}, seconds=0.1, windows={0: (900, 2100)})  # confirmed
            with pytest.raises(SSC32LimitError, match="the range you confirmed"):
                arm.move_pulses({0: 2200}, seconds=0.1, windows={0: (900, 2100)})


def test_move_into_the_table_is_refused_before_sending() -> None:
    with FakeSSC32(time_scale=0.02) as board:
        port = board.serve_pty()
        with SSC32Arm(port=port) as arm:
            arm.home()
            sent = len(board.lines)
            with pytest.raises(SSC32LimitError, match="below the table"):
                arm.move([0.0, 60.0, 60.0, 0.0])
            time.sleep(0.1)
            assert not any(line.startswith("#") for line in board.lines[sent:])


@pytest.mark.parametrize(
    "name", ["timeout_factor", "timeout_margin_s", "reply_timeout_s", "poll_s", "home_seconds",
             "gripper_seconds", "max_speed_deg_s"],
)  # fmt: skip
@pytest.mark.parametrize("value", [float("nan"), float("-inf"), -1.0, "fast"])
def test_timing_parameters_are_checked(name, value) -> None:
    if name == "max_speed_deg_s" and value == float("-inf"):
        value = -5.0
    with pytest.raises(ValueError, match=name):
        SSC32Arm(port="loop://", **{name: value})


def test_infinite_timeouts_are_refused() -> None:
    """A NaN or infinite timeout_factor let a stalled servo hang the arm forever (issue 12)."""
    for v in (float("inf"), float("nan"), 0.5):
        with pytest.raises(ValueError, match="timeout_factor"):
            SSC32Arm(port="loop://", timeout_factor=v)


def test_a_board_lost_mid_session_is_one_clear_error() -> None:
    board = FakeSSC32(time_scale=0.02)
    port = board.serve_pty()
    arm = SSC32Arm(port=port).open()
    arm.home()
    board.close()  # the board is unplugged: the pty goes away
    q = arm.joints()
    q[0] -= 5
    with pytest.raises(SSC32LostError, match=f"lost the SSC-32 on {port}"):
        arm.move(q)
        arm.move(q)  # a write may still go into the kernel's buffer once
    assert not arm.is_open
    arm.close()  # safe after a loss


def _cli(args: list[str], **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "empirobot", *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        **kw,
    )


@pytest.mark.skipif(not hasattr(signal, "SIGHUP"), reason="POSIX signals")
@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP"])
def test_signals_stop_the_arm_like_ctrl_c(signame: str, tmp_path: Path) -> None:
    """calibrate goes home (1.5 s moves on a real-time board); the signal arrives mid-move:
    STOP is sent to every channel, the move does not finish, one line, no traceback."""
    sig = getattr(signal, signame)
    with FakeSSC32(time_scale=1.0) as board:
        port = board.serve_pty()
        proc = _cli(["calibrate", "--port", port, "--cell", str(tmp_path / "cell.toml")])
        assert eventually(lambda: any("P" in ln for ln in board.lines), timeout=20)
        assert eventually(lambda: board.moving(), timeout=5)  # a move is under way
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=20)
        assert proc.returncode == 128 + sig, (out, err)
        assert f"stopped by {signame}" in err
        assert "Traceback" not in out + err
        assert set(board.stops) >= {0, 1, 2, 3, 4}
        assert not board.moving()  # stopped where it was, not carried on to the target
    assert not (tmp_path / "cell.toml").exists()


def test_a_board_unplugged_during_a_command(hardware_app) -> None:
    """doctor's small move: the board disappears in the middle; one line names the port."""
    from typer.testing import CliRunner

    moved = threading.Event()
    board = FakeSSC32(time_scale=0.5, on_line=lambda ln: ln.startswith("#0P") and moved.set())
    port = board.serve_pty()

    def unplug() -> None:
        moved.wait(20)
        board.close()

    threading.Thread(target=unplug, daemon=True).start()
    result = CliRunner().invoke(hardware_app, ["doctor", "--port", port])
    board.close()
    assert result.exit_code == 1, result.output
    assert f"lost the SSC-32 on {port}" in " ".join(result.output.split())
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_a_channel_the_board_does_not_have_is_one_line(hardware_app, tmp_path: Path) -> None:
    """channel = 99 in cell.toml was accepted, then crashed when the arm opened (issue 12)."""
    from typer.testing import CliRunner

    from empirobot.config import save_cell_config

    cell = tmp_path / "cell.toml"
    save_cell_config(cell, default_cell_config())
    text = cell.read_text()
    i = text.index("[servos.wrist]")
    cell.write_text(text[:i] + text[i:].replace("channel = 3", "channel = 99", 1))
    args = ["doctor", "--port", "/dev/null", "--cell", str(cell)]
    result = CliRunner().invoke(hardware_app, args)
    assert result.exit_code == 1
    assert "99" in result.output and "channel" in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
