"""teach as a person uses it: a real terminal (tmux), keys one at a time, the fake board
on a pty and a replayed image folder. Skipped without tmux."""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from empirobot.robot.ssc32_emulator import FakeSSC32

pytest.importorskip("serial")
if shutil.which("tmux") is None:
    pytest.skip("needs tmux", allow_module_level=True)

SAMPLE = Path(__file__).resolve().parents[1] / "src" / "empirobot" / "data" / "sample_frame.png"
RUNNER = """import sys, typer
from empirobot.commands import register_all
app = typer.Typer(add_completion=False)
register_all(app, only=("hardware",))
app(sys.argv[1:], prog_name="empirobot")
"""


SOCKET = f"empirobot-test-{os.getpid()}"  # a private tmux server, never the user's


def _tmux(*args: str) -> str:
    cmd = ["tmux", "-L", SOCKET, *args]
    return subprocess.run(cmd, capture_output=True, text=True, check=False).stdout


def _wait_screen(session: str, text: str, timeout: float = 20.0) -> str:
    deadline = time.monotonic() + timeout
    screen = ""
    while time.monotonic() < deadline:
        screen = _tmux("capture-pane", "-t", session, "-p")
        if text in screen:
            return screen
        time.sleep(0.1)
    raise AssertionError(f"{text!r} never appeared on the screen:\n{screen}")


@pytest.fixture
def session(tmp_path: Path):
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(3):
        shutil.copy(SAMPLE, frames / f"f{i}.png")
    (tmp_path / "run.py").write_text(RUNNER)
    name = f"empirobot-test-{os.getpid()}"
    with FakeSSC32(time_scale=0.1) as board:
        port = board.serve_pty()
        cmd = (
            f"cd {tmp_path} && {sys.executable} run.py teach --arm ssc32 --port {port} "
            f"--camera frames --out taught.csv; echo EXIT=$?; sleep 30"
        )
        _tmux("new-session", "-d", "-s", name, "-x", "100", "-y", "40", cmd)
        try:
            yield name, board, tmp_path
        finally:
            sock = _tmux("display-message", "-p", "#{socket_path}").strip()
            _tmux("kill-server")  # the private server only (-L SOCKET)
            if sock:
                Path(sock).unlink(missing_ok=True)


def test_teach_in_a_terminal(session) -> None:
    name, _board, folder = session
    _wait_screen(name, "parts seen at home (look 1")
    for key in ("1", "-", "-", "a", "2", "+", "b"):
        _tmux("send-keys", "-t", name, key)
        time.sleep(0.3)
    screen = _wait_screen(name, "taught 1 example(s) -> taught.csv")
    assert ">  2 shoulder     -5.0 deg" in screen  # the live screen follows the keys
    _tmux("send-keys", "-t", name, "q")
    _wait_screen(name, "EXIT=0")
    lines = (folder / "taught.csv").read_text().splitlines()
    assert len(lines) == 2 and lines[0].startswith("scene,a_kx,a_ky,a_angle_deg,")
    # the grasp at base 80, shoulder -10; the place at shoulder -5
    assert lines[1].startswith("arm:ssc32:") and ",80.0000,-10.0000,-20.0000," in lines[1]
    assert ",80.0000,-5.0000,-20.0000," in lines[1]


def test_ctrl_c_in_a_terminal_stops_the_arm(session) -> None:
    name, board, _ = session
    _wait_screen(name, "parts seen at home (look 1")
    _tmux("send-keys", "-t", name, "C-c")
    screen = _wait_screen(name, "EXIT=130")
    assert "interrupted" in screen
    deadline = time.monotonic() + 2.0  # the board's thread may still be reading the STOPs
    while board.stops[-5:] != [0, 1, 2, 3, 4] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert board.stops[-5:] == [0, 1, 2, 3, 4]
