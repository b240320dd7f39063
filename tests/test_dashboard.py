"""The dashboard without a browser: STOP on the fake board, PAUSE, the server's guards
(token, Host, control header), a learning run stopped over HTTP with the store intact, the
read-only view of a data folder, and the teach camera view."""

from __future__ import annotations

import json
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from dashboard_helpers import integrity, trained_folder
from empirobot.dashboard import attach, watch_camera, watch_folder
from empirobot.dashboard.controls import Controls, GuardedArm
from empirobot.errors import RunStopped

FAST = {"home_seconds": 0.2, "gripper_seconds": 0.1, "reply_timeout_s": 0.2}


def _get(url: str, headers: dict[str, str] | None = None) -> tuple[int, bytes]:
    req = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read()


def _post(url: str, headers: dict[str, str] | None = None) -> tuple[int, bytes]:
    req = urllib.request.Request(url, data=b"", method="POST", headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read()


def _with_query(url: str, path: str, token: str | None) -> str:
    base = url.split("?")[0]
    return base + path + (f"?token={token}" if token is not None else "")


# --------------------------------------------------------------------------- STOP, PAUSE


def test_stop_reaches_the_fake_board_during_a_move() -> None:
    """STOP from another thread freezes a move in progress on the board (STOP to every
    channel), the move returns at once, and the next command raises RunStopped without
    sending anything."""
    pytest.importorskip("serial")
    from empirobot.robot.ssc32 import SSC32Arm
    from empirobot.robot.ssc32_emulator import FakeSSC32

    with FakeSSC32() as board:
        arm = SSC32Arm(port=board.serve_pty(), baud=115200, max_speed_deg_s=1000.0, **FAST)
        with arm:
            arm.home()
            controls = Controls(stop_arm=arm.stop)
            guarded = GuardedArm(arm, controls)
            q0 = arm.joints()
            q1 = q0.copy()
            q1[0] -= 60.0  # base: a 2 s move
            start_us = board.pulse(0)
            took: dict[str, float] = {}

            def move() -> None:
                t0 = time.monotonic()
                guarded.move(q1, seconds=2.0)
                took["s"] = time.monotonic() - t0

            mover = threading.Thread(target=move)
            mover.start()
            time.sleep(0.5)
            controls.stop()
            mover.join(timeout=5.0)
            assert not mover.is_alive()
            assert took["s"] < 1.5, "the move ran on after STOP"
            assert set(board.stops) >= {0, 1, 2, 3, 4}  # 4 joints and the gripper
            frozen = board.pulse(0)
            target_us = int(arm.pulses()[0])
            assert min(start_us, target_us) + 50 < frozen < max(start_us, target_us) - 50
            sent = len(board.lines)
            with pytest.raises(RunStopped, match="STOP"):
                guarded.move(q0, seconds=0.5)
            with pytest.raises(RunStopped):
                guarded.home()
            assert board.lines[sent:] == []  # nothing sent after STOP
            time.sleep(0.3)
            assert board.pulse(0) == frozen


def test_pause_holds_the_loop_until_resume_or_stop() -> None:
    from empirobot.sim.cell import SimCell

    cell = SimCell(seed=0)
    controls = Controls()
    arm = GuardedArm(cell.arm, controls)
    assert np.allclose(arm.joints(), cell.arm.joints())
    assert arm.limits_deg is cell.arm.limits_deg
    controls.pause()
    assert controls.state == "paused"
    done = threading.Event()
    thread = threading.Thread(target=lambda: (arm.home(), done.set()))
    thread.start()
    time.sleep(0.4)
    assert not done.is_set(), "PAUSE did not hold the arm's next command"
    controls.resume()
    assert done.wait(2.0)
    thread.join()
    controls.pause()
    errors: list[BaseException] = []

    def held() -> None:
        try:
            arm.grip(True)
        except RunStopped as exc:
            errors.append(exc)

    thread = threading.Thread(target=held)
    thread.start()
    time.sleep(0.2)
    controls.stop()
    thread.join(timeout=2.0)
    assert len(errors) == 1 and controls.state == "stopped"
    controls.pause()  # no effect once stopped
    assert controls.state == "stopped"


# --------------------------------------------------------------------------- a run


@pytest.fixture
def folder(tmp_path_factory, tmp_path: Path) -> Path:
    return trained_folder(tmp_path_factory, tmp_path / "data")


def _open(folder: Path):
    from empirobot.learning.folder import SimFolder

    f = SimFolder.open(folder, 0, "hobby")
    return f.robot, f.cell, f.store


def test_a_run_stopped_over_http_keeps_the_store_intact(folder: Path) -> None:
    from empirobot.learning.experiment import scene_seed

    robot, cell, store = _open(folder)
    said: list[str] = []
    ran = 0
    pressed: dict[str, int] = {}
    with store:
        start = store.count("episodes")
        with attach(robot, data_dir=folder, say=said.append) as dash:
            url = dash.url

            def press_stop_after_5() -> None:
                for _ in range(300):
                    state = json.loads(_get(_with_query(url, "state", None))[1])
                    if len(state["episodes"]) >= 5:
                        break
                    time.sleep(0.05)
                pressed["code"] = _post(
                    _with_query(url, "control/stop", None), {"X-Empirobot": "1"}
                )[0]

            presser = threading.Thread(target=press_stop_after_5)
            presser.start()
            for i in range(100000):
                cell.reset(scene_seed(0, 5, start + i))
                robot.episode(None)
                ran += 1
            raise AssertionError("STOP did not end the run")  # pragma: no cover
        presser.join()
        assert pressed["code"] == 200
        n = store.count("episodes")
    assert not isinstance(robot.arm, GuardedArm) and robot.observer is None  # restored
    ok, count, ids = integrity(folder / "experience.sqlite3")
    assert ok == "ok"
    assert count == n == start + ran  # every finished episode, nothing of the one in flight
    assert ids == list(range(1, count + 1))
    assert said[0].startswith("dashboard: http://127.0.0.1:")
    assert said[-1].startswith("stopped: STOP pressed") and f"holds {n} episode(s)" in said[-1]
    lines = (folder / "dashboard" / "episodes.jsonl").read_text().splitlines()
    rows = [json.loads(x) for x in lines]
    assert [r["id"] for r in rows] == list(range(start + 1, n + 1))
    # the server is gone with the block
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(_with_query(url, "state", None), timeout=2)


def test_tokens_hosts_and_control_header(folder: Path) -> None:
    robot, _, store = _open(folder)
    with store, attach(robot, token="s3cret", say=None) as dash:
        url = dash.url
        assert url.endswith("/?token=s3cret")
        for path in ("", "state", "events", "frame/live.jpg", "episode/1/frames"):
            assert _get(_with_query(url, path, None))[0] == 403, path
            assert _get(_with_query(url, path, "wrong"))[0] == 403, path
        code, body = _get(_with_query(url, "", "s3cret"))
        assert code == 200 and b'<canvas id="memory"' in body
        assert _get(_with_query(url, "static/app.js", None))[0] == 200  # no data in assets
        assert _get(_with_query(url, "state", "s3cret"), {"Host": "evil.example:80"})[0] == 403
        stop = _with_query(url, "control/stop", "s3cret")
        assert _post(stop)[0] == 403  # no X-Empirobot header: another site's form
        assert _post(_with_query(url, "control/stop", "bad"), {"X-Empirobot": "1"})[0] == 403
        assert not dash.stopped
        code, body = _post(_with_query(url, "control/pause", "s3cret"), {"X-Empirobot": "1"})
        assert code == 200 and json.loads(body)["state"] == "paused" and dash.paused
        _post(_with_query(url, "control/resume", "s3cret"), {"X-Empirobot": "1"})
        assert not dash.paused
    # any address but the loopback: a token is made up and asked for
    robot, _, store = _open(folder)
    with store, attach(robot, host="0.0.0.0", say=None) as dash:
        token = dash.token
        assert token and len(token) >= 20 and f"?token={token}" in dash.url
        assert _get(_with_query(dash.url, "state", None))[0] == 403
        assert _get(_with_query(dash.url, "state", token))[0] == 200


def test_the_observer_never_raises_into_the_loop(folder: Path) -> None:
    from empirobot.dashboard.hub import Hub
    from empirobot.dashboard.recorder import Recorder
    from empirobot.learning.events import EpisodeDone

    class Broken:
        memory = None  # every memory read fails

    rec = Recorder(Hub("t"), Broken())
    rec(EpisodeDone(result=None, index=1, rules={}))
    rec.close()
    assert rec.errors >= 1 and "AttributeError" in rec.last_error


def test_serve_shows_a_folder_read_only(folder: Path, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from empirobot.cli import app
    from empirobot.learning.experiment import scene_seed

    robot, cell, store = _open(folder)
    with store, attach(robot, data_dir=folder, say=None):
        for i in range(6):
            cell.reset(scene_seed(0, 5, 50 + i))
            robot.episode(None)
    db = folder / "experience.sqlite3"
    with watch_folder(folder, say=None, poll_s=0.1) as dash:
        state = json.loads(_get(_with_query(dash.url, "state", None))[1])
        rows = state["episodes"]
        assert state["status"]["state"] == "watching" and not state["status"]["controls"]
        assert [r["id"] for r in rows] == list(range(1, 9))
        assert rows[0]["parts"] == []  # from the store alone (no dashboard then)
        assert rows[-1]["parts"] and rows[-1]["grasp"]["used"]  # the dashboard's row
        kept = [r for r in rows if r["frames"]]
        assert kept, "the first episode under a dashboard keeps its frames"
        info = json.loads(_get(_with_query(dash.url, f"episode/{kept[0]['id']}/frames", None))[1])
        assert len(info["frames"]) == len(kept[0]["frames"]) >= 4
        code, jpg = _get(_with_query(dash.url, f"episode/{kept[0]['id']}/frame/0.jpg", None))
        assert code == 200 and jpg[:2] == b"\xff\xd8"
        code, _ = _post(_with_query(dash.url, "control/stop", None), {"X-Empirobot": "1"})
        assert code == 409  # nothing to stop from here
        # a run that goes on in another process shows up
        with robot.store.__class__(db) as writer:
            writer.record_episode({"mode": "episode", "success": True}, robot.memory, [])
        for _ in range(50):
            state = json.loads(_get(_with_query(dash.url, "state", None))[1])
            if len(state["episodes"]) == 9:
                break
            time.sleep(0.1)
        assert len(state["episodes"]) == 9
    assert integrity(db)[0] == "ok"
    result = CliRunner().invoke(app, ["serve", "--data", str(tmp_path / "nothing")])
    assert result.exit_code == 1 and "no experience.sqlite3 here" in result.output


def test_serve_never_writes(folder: Path) -> None:
    """The watcher's connection is read-only: SQLite itself refuses a write through it."""
    import sqlite3

    from empirobot.dashboard.folder import open_read_only

    con = open_read_only(folder / "experience.sqlite3")
    with pytest.raises(sqlite3.OperationalError, match="readonly"):
        con.execute("DELETE FROM episodes")
    con.close()
    assert integrity(folder / "experience.sqlite3")[1] == 2


def test_watch_camera_for_teach() -> None:
    from empirobot.sim.cell import SimCell

    cell = SimCell(seed=0)
    with watch_camera(cell.camera, cell.arm, fps=20.0, say=None) as dash:
        for _ in range(50):
            code, jpg = _get(_with_query(dash.url, "frame/live.jpg", None))
            state = json.loads(_get(_with_query(dash.url, "state", None))[1])
            if state["frame"]["seq"] >= 2:
                break
            time.sleep(0.05)
        assert code == 200 and jpg[:2] == b"\xff\xd8" and state["frame"]["caption"] == "camera"
        dash.arm.home()
        _post(_with_query(dash.url, "control/stop", None), {"X-Empirobot": "1"})
        with pytest.raises(RunStopped):
            dash.arm.home()


def test_closed_pages_leave_no_stream_behind() -> None:
    """Pages that close end their event streams on the server (none keeps writing to a
    closed socket); a page still open gets every message."""
    import http.client

    from empirobot.dashboard import Dashboard
    from empirobot.dashboard.hub import Hub

    hub = Hub("t")
    dash = Dashboard(hub, None).start(None)
    try:
        port = dash.server.port
        for _ in range(3):
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
            c.request("GET", "/events")
            assert b"event: hello" in c.getresponse().read(40)
            c.close()
        keep = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
        keep.request("GET", "/events")
        stream = keep.getresponse()
        got = b""
        while b"event: hello" not in got or not got.endswith(b"\n\n"):
            got += stream.read1(65536)  # the page has its snapshot: what follows is pushed
        for i in range(50):
            hub.publish("status", {"message": f"m{i}"})
        connections = dash.server.server.server_state.connections
        for _ in range(50):
            if len(connections) == 1:
                break
            time.sleep(0.1)
        assert len(connections) == 1  # only the page still open
        got = b""
        while b'"message":"m49"' not in got:
            got += stream.read1(65536)
        assert all(f'"message":"m{i}"'.encode() in got for i in range(50))
        keep.close()
    finally:
        dash.close()


def _spawn(args: list[str], cwd: Path, stdin=None):
    """The empirobot command in its own process, and a function giving its dashboard URL."""
    import os
    import subprocess
    import sys

    exe = Path(sys.executable).parent / "empirobot"
    env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="200")
    proc = subprocess.Popen(
        [str(exe), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        stdin=stdin,
        text=True,
        cwd=cwd,
        env=env,
    )
    assert proc.stdout is not None
    lines: list[str] = []
    for line in proc.stdout:
        lines.append(line)
        if line.startswith("dashboard: "):
            return proc, line.split(" ", 1)[1].strip(), lines
    proc.wait()
    raise AssertionError("no dashboard address: " + "".join(lines))


def _finished(proc, lines: list[str]) -> str:
    """Wait for a spawned command to end (killed if it hangs); its whole output, with its
    exit code 0 asserted."""
    try:
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines) + out
    assert proc.returncode == 0, text
    return text


def test_run_dashboard_stop_ends_the_run(tmp_path: Path) -> None:
    args = ["run", "--arm", "sim", "--camera", "sim", "--episodes", "100000", "--data", "d"]
    proc, url, lines = _spawn([*args, "--dashboard"], tmp_path)
    try:
        for _ in range(600):
            state = json.loads(_get(_with_query(url, "state", None))[1])
            if len(state["episodes"]) >= 3:
                break
            time.sleep(0.1)
        assert _post(_with_query(url, "control/stop", None), {"X-Empirobot": "1"})[0] == 200
    except BaseException:
        proc.kill()
        raise
    text = _finished(proc, lines)
    ok, n, ids = integrity(tmp_path / "d" / "experience.sqlite3")
    assert ok == "ok" and n >= 3 and ids == list(range(1, n + 1))
    assert f"the store holds {n} episode(s)" in text and "before STOP" in text


def test_teach_dashboard_shows_the_camera_and_stops_the_arm(tmp_path: Path) -> None:
    import subprocess

    args = ["teach", "--arm", "sim", "--camera", "sim", "--out", "t.csv", "--dashboard"]
    proc, url, lines = _spawn(args, tmp_path, stdin=subprocess.PIPE)
    assert proc.stdin is not None
    try:
        for _ in range(100):
            state = json.loads(_get(_with_query(url, "state", None))[1])
            if state["frame"]["seq"] >= 2:
                break
            time.sleep(0.1)
        code, jpg = _get(_with_query(url, "frame/live.jpg", None))
        assert code == 200 and jpg[:2] == b"\xff\xd8" and state["status"]["controls"]
        assert _post(_with_query(url, "control/stop", None), {"X-Empirobot": "1"})[0] == 200
        proc.stdin.write("1+\n")  # the next jog after STOP ends the session
        proc.stdin.flush()
    except BaseException:
        proc.kill()
        raise
    text = _finished(proc, lines)
    assert "stopped: STOP pressed on the dashboard" in text and "nothing recorded" in text
