"""A live web page of the learning robot, with STOP, PAUSE and RESUME (issue 14).

Three ways in:

- ``with attach(robot, data_dir=...) as dash:`` around a learning loop: the page shows the
  camera with the Fig. 2 overlay, the parts and their ART-1 match values, rule 1's choice and
  the rule applied after the camera test, the learning curve, the episode log (each row
  opens that episode's frames) and the memory of reliabilities over the table. STOP stops
  the arm at once and ends the run between two commands (`RunStopped`, caught by `attach`
  on its way out: the command ends cleanly, the store holds every finished episode).
- ``with watch_camera(camera, arm) as dash:`` the camera live while a person jogs the arm.
- ``with watch_folder(data) as dash:`` a data folder, finished or still being written, read
  only (`empirobot serve`).

Needs starlette and uvicorn (``pip install 'empirobot[dashboard]'``); the page's assets ship
in the package.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from empirobot.dashboard.controls import Controls, GuardedArm, arm_stopper
from empirobot.dashboard.hub import Hub
from empirobot.errors import RunStopped

__all__ = [
    "Controls",
    "Dashboard",
    "GuardedArm",
    "Hub",
    "attach",
    "attach_if",
    "watch_camera",
    "watch_camera_if",
    "watch_folder",
]


class Dashboard:
    """A running dashboard: its `hub`, its `controls` (None when watching a folder), the
    web `server` and its `url` (and, from `watch_camera`, the `arm` and `camera` to use)."""

    arm: Any = None
    camera: Any = None

    def __init__(
        self,
        hub: Hub,
        controls: Controls | None,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        token: str | None = None,
    ) -> None:
        from empirobot.dashboard.server import Server, build_app, is_loopback, make_token, url

        self.hub = hub
        self.controls = controls
        self.token = make_token(host, token)
        app = build_app(hub, token=self.token, loopback=is_loopback(host), control=self.control)
        self.server = Server(app, host, port)
        self.url = url(host, self.server.port, self.token)
        hub.publish("status", {"controls": controls is not None})

    @property
    def stopped(self) -> bool:
        """Whether STOP was pressed."""
        return self.controls is not None and self.controls.stopped

    @property
    def paused(self) -> bool:
        """Whether PAUSE holds the loop."""
        return self.controls is not None and self.controls.paused

    def checkpoint(self) -> None:
        """For a loop between its episodes: waits while paused, raises RunStopped after STOP."""
        if self.controls is not None:
            self.controls.checkpoint()

    def control(self, action: str) -> dict[str, Any]:
        """Carry out a button ("stop", "pause", "resume"); returns the new status."""
        if self.controls is None:
            raise LookupError("this dashboard watches a folder: stop the run where it runs")
        getattr(self.controls, action)()
        state = self.controls.state
        message = {"stopped": "STOP pressed: the arm was stopped", "paused": "paused"}.get(
            state, "running"
        )
        self.hub.publish("status", {"state": state, "message": message})
        return dict(self.hub.status)

    def start(self, say: Callable[[str], Any] | None = print) -> Dashboard:
        """Start the web server and tell ``say`` the page's address."""
        self.server.start()
        if say is not None:
            say(f"dashboard: {self.url}")
        return self

    def close(self, state: str = "finished", message: str = "") -> None:
        """Tell the pages the run is over, end their streams and stop the server."""
        self.hub.publish("status", {"state": state, "message": message})
        time.sleep(0.3)  # the pages' streams pick the last status up (they poll at 0.1 s)
        self.hub.close()
        self.server.stop()


@contextlib.contextmanager
def attach(
    robot: Any,
    *,
    data_dir: str | Path | None = None,
    host: str = "127.0.0.1",
    port: int = 0,
    token: str | None = None,
    title: str = "empirobot",
    say: Callable[[str], Any] | None = print,
    catch: bool = True,
) -> Iterator[Dashboard]:
    """A dashboard of ``robot`` (a LearningRobot) for the ``with`` block: sets its observer,
    wraps its arm in a `GuardedArm`, serves the page and says its URL. Frames and rows of
    the episodes go to ``data_dir/dashboard`` when given (for `empirobot serve`). A
    RunStopped raised in the block (STOP) ends the block cleanly with a message (``catch``
    False: and goes on to the caller); the robot's arm and observer are restored on the way
    out."""
    from empirobot.dashboard.recorder import Recorder

    hub = Hub(title)
    inner = robot.arm
    controls = Controls(stop_arm=arm_stopper(inner))
    folder = None if data_dir is None else Path(data_dir) / "dashboard"
    recorder = Recorder(hub, robot, frames_dir=folder)
    dash = Dashboard(hub, controls, host=host, port=port, token=token)
    if robot.store is not None:
        from empirobot.dashboard.folder import past_rows

        for row in past_rows(robot.store, folder):
            hub.publish("episode", row)
    old_observer = robot.observer
    robot.arm, robot.observer = GuardedArm(inner, controls), recorder
    state, message = "finished", "the run ended"
    try:
        dash.start(say)
        hub.publish("status", {"state": "running", "message": "learning"})
        yield dash
    except RunStopped as exc:
        state, message = "stopped", str(exc)
        n = robot.store.count("episodes") if robot.store is not None else None
        held = f"; the store holds {n} episode(s)" if n is not None else ""
        if say is not None:
            say(f"stopped: {exc}; the episode in flight was not recorded{held}")
        if not catch:
            raise
    except BaseException as exc:
        state, message = "failed", f"{type(exc).__name__}: {exc}"
        raise
    finally:
        robot.arm, robot.observer = inner, old_observer
        recorder.close()
        dash.close(state, message)


@contextlib.contextmanager
def watch_folder(
    data: str | Path,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    token: str | None = None,
    say: Callable[[str], Any] | None = print,
    poll_s: float = 0.5,
) -> Iterator[Dashboard]:
    """A dashboard of the data folder ``data`` (read only) for the ``with`` block."""
    from empirobot.dashboard.folder import FolderWatcher

    hub = Hub(f"empirobot: {data}")
    watcher = FolderWatcher(hub, Path(data), poll_s=poll_s)
    try:
        dash = Dashboard(hub, None, host=host, port=port, token=token).start(say)
    except BaseException:
        watcher.close()
        raise
    try:
        yield dash
    finally:
        watcher.close()
        dash.close("finished", "the dashboard was closed")


class SharedCamera:
    """A Camera two threads capture from in turn (one lock around ``capture``)."""

    def __init__(self, camera: Any, lock: threading.Lock) -> None:
        self.camera = camera
        self.lock = lock

    def capture(self) -> Any:
        with self.lock:
            return self.camera.capture()

    def close(self) -> None:
        self.camera.close()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.camera, name)


@contextlib.contextmanager
def watch_camera(
    camera: Any,
    arm: Any = None,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    token: str | None = None,
    fps: float = 5.0,
    say: Callable[[str], Any] | None = print,
) -> Iterator[Dashboard]:
    """The camera live (``fps`` frames a second, captured on a thread of its own) while a
    person jogs ``arm``; STOP stops the arm (its ``stop()``) and the next command raises
    RunStopped (caught on the way out, with a message). Yields the dashboard; ``dash.arm``
    is the guarded arm to jog with and ``dash.camera`` the camera to capture from (both
    threads capture in turn)."""
    from empirobot.dashboard.frames import View, annotate, jpeg

    hub = Hub("empirobot teach: the camera live")
    controls = Controls(stop_arm=arm_stopper(arm)) if arm is not None else None
    dash = Dashboard(hub, controls, host=host, port=port, token=token)
    lock = threading.Lock()
    latest: dict[str, Any] = {"frame": None, "n": 0, "jpeg": None, "encoded": -1}
    done = threading.Event()

    def grab() -> None:
        while not done.wait(1.0 / fps):
            try:
                with lock:
                    frame = camera.capture()
            except Exception as exc:  # a camera hiccup: show it, try again
                hub.publish("status", {"message": f"camera: {exc}"})
                continue
            latest["frame"], latest["n"] = frame, latest["n"] + 1
            hub.publish("frame", {"seq": latest["n"], "caption": "camera"})

    def live() -> tuple[bytes, str] | None:
        frame, n = latest["frame"], latest["n"]
        if frame is None:
            return None
        if latest["encoded"] != n:
            latest["jpeg"], latest["encoded"] = jpeg(annotate(View(frame, "camera"))), n
        return latest["jpeg"], "camera"

    hub.live_jpeg = live
    hub.table_jpeg = lambda: (live() or (None, ""))[0]
    dash.arm = GuardedArm(arm, controls) if arm is not None and controls else arm
    dash.camera = SharedCamera(camera, lock)
    thread = threading.Thread(target=grab, name="dashboard-camera", daemon=True)
    state, message = "finished", "teaching ended"
    try:
        dash.start(say)
        thread.start()
        hub.publish("status", {"state": "running", "message": "teaching: jog the arm"})
        yield dash
    except RunStopped as exc:
        state, message = "stopped", str(exc)
        if say is not None:
            say(f"stopped: {exc}")
    finally:
        done.set()
        if thread.is_alive():
            thread.join(timeout=5.0)
        dash.close(state, message)


def attach_if(on: bool, robot: Any, **kw: Any) -> contextlib.AbstractContextManager[Any]:
    """`attach` for a command's ``--dashboard`` (without it, a block that yields None); the
    page's title names the data folder (``data_dir``)."""
    if not on:
        return contextlib.nullcontext()
    return attach(robot, title=f"empirobot: {kw.get('data_dir')}", **kw)


def watch_camera_if(
    on: bool, camera: Any, arm: Any, **kw: Any
) -> contextlib.AbstractContextManager[Any]:
    """`watch_camera` for `teach --dashboard` (without it, a block that yields None): use
    the yielded ``dash.arm`` and ``dash.camera`` inside."""
    return watch_camera(camera, arm, **kw) if on else contextlib.nullcontext()
