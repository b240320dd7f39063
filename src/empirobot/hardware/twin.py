"""The twin: a fake SSC-32 whose servo outputs drive a simulated cell, and a camera on it.

`Twin(config, seed)` holds a SimCell (its hidden truth included: servo offsets, gains,
non-linearity, deadband, backlash, sag, link lengths, camera errors: the hobby profile by
default) and serves:

- the board: a `FakeSSC32` on a pseudo-terminal (`port`), speaking the real protocol with
  its timed moves and its ``Q`` / ``QP`` replies. After every command line it reads the
  pulses its servos are at now and drives the cell's arm with them
  (`SimArm.move_pulses`, through the cell's hidden servo model); the gripper channel closes
  the cell's gripper when its pulse is nearer `closed_us` than `open_us`. A channel still
  off (no command since power-up) keeps the cell's pose.
- the camera: an HTTP snapshot URL on 127.0.0.1 (`camera`, ``http://127.0.0.1:P/frame.png``)
  that renders the cell afresh for every request, after syncing the arm to the board, so
  no frame is older than the last move. `empirobot.robot.webcam.SnapshotCamera` opens it as
  it opens any network camera with a snapshot URL.

The driver (SSC32Arm) and the camera client know nothing of the twin. The twin watches
what the board is told: every group move whose target, read through the cell's NOMINAL
servo calibration, lies beyond cell.toml's limits by more than `limit_margin_deg` (default:
the hidden servo error bound + 1 deg, what a driver calibrated or not can be off by), or
outside 500..2500 us, is counted; so are moves the cell refuses (into the table), which go
as far as they can: the arm stops where it touches the table, as a real arm would. It judges
each scene by the cell's truth (`truth.assembled()`), which the robot never reads.
`time_scale` < 1 runs the board's timed moves faster than real time. `twin_session` is
`empirobot twin`: the twin attended by a person at its console, or rehearsed.
"""

from __future__ import annotations

import contextlib
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError
from empirobot.robot.ssc32_emulator import FakeSSC32

MAX_EXAMPLES = 10  # out-of-limit commands kept verbatim in the report


class TwinValueError(EmpirobotError, ValueError):
    """A bad value for the twin (a time scale, a margin, a port): one line for the user."""


@dataclass(frozen=True)
class SceneOutcome:
    """One scene laid out on the twin and what the truth says of it at its end."""

    label: str
    assembled: bool
    grasped: bool  # A was held at some moment of the scene


@dataclass(frozen=True)
class TwinReport:
    """What the twin's board was told and what its truth saw (counts since the start)."""

    lines: int  # command lines received
    moves: int  # group moves received
    out_of_limits: int  # moves with a target beyond the limits (+ margin) or 500..2500 us
    examples: tuple[str, ...]  # the first out-of-limit moves, with why
    refused: int  # moves the cell refused (into the table): carried out up to the contact
    refusals: tuple[str, ...]  # the first of them, with why
    faults: tuple[str, ...]  # the twin's own errors (a bug if any), with the line
    stops: int  # STOP commands received (one per channel)
    frames: int  # camera frames served
    scenes: tuple[SceneOutcome, ...]
    limit_margin_deg: float

    def lines_text(self) -> list[str]:
        """The report as lines of plain text."""
        out = [
            f"board: {self.lines} command line(s), {self.moves} move(s), {self.stops} STOP(s); "
            f"camera: {self.frames} frame(s)",
            f"moves outside the limits (margin {self.limit_margin_deg:g} deg): "
            f"{self.out_of_limits}",
        ]
        out += [f"  {e}" for e in self.examples]
        out.append(f"moves stopped by the table (the arm went as far as it could): {self.refused}")
        out += [f"  {e}" for e in self.refusals]
        if self.faults:
            out.append(f"twin faults (please report): {len(self.faults)}")
            out += [f"  {e}" for e in self.faults[:MAX_EXAMPLES]]
        if self.scenes:
            done = sum(s.assembled for s in self.scenes)
            out.append(f"scenes: {len(self.scenes)}, assembled by the truth: {done}")
        return out


class _TwinBoard(FakeSSC32):
    """A FakeSSC32 that tells its twin about every line, after carrying it out."""

    def __init__(self, twin: Twin, **kw: Any) -> None:
        super().__init__(**kw)
        self._twin = twin

    def _line(self, line: bytes) -> bytes:
        out = super()._line(line)
        self._twin._after_line(line.decode("ascii", "replace"))
        return out


@dataclass
class _Counts:
    lines: int = 0
    moves: int = 0
    out_of_limits: int = 0
    examples: list[str] = field(default_factory=list)
    refused: int = 0
    refusals: list[str] = field(default_factory=list)
    faults: list[str] = field(default_factory=list)
    frames: int = 0
    scenes: list[SceneOutcome] = field(default_factory=list)


class Twin:
    """A simulated cell behind a fake SSC-32 (pty) and an HTTP camera (module docstring).

    config: the cell (None = the hobby cell, `CellConfig.for_profile("hobby")`); seed: its
    hidden truth and first scene;
    time_scale: multiplies every timed move (0.05 = twenty times faster than real time);
    limit_margin_deg: see the module docstring (None = servo_offset_max_deg + 1);
    http_port: the camera's port on 127.0.0.1 (0 = any free one). `start()` serves both;
    `close()` stops them. Thread-safe: the board, the camera and `lay_out` share one lock.
    """

    def __init__(
        self,
        config: Any = None,
        *,
        seed: int = 0,
        time_scale: float = 1.0,
        limit_margin_deg: float | None = None,
        http_port: int = 0,
    ) -> None:
        from empirobot.backends import make_cell
        from empirobot.config import JOINTS

        for name, v in (("time_scale", time_scale), ("limit_margin_deg", limit_margin_deg)):
            if v is not None and (not math.isfinite(float(v)) or float(v) < 0):
                raise TwinValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if float(time_scale) <= 0:
            raise TwinValueError(f"time_scale must be > 0, got {time_scale!r}")
        if isinstance(http_port, bool) or not 0 <= int(http_port) <= 65535:
            raise TwinValueError(f"http_port must be 0..65535, got {http_port!r}")
        if config is None:
            from empirobot.config import CellConfig

            config = CellConfig.for_profile("hobby")
        self.cell = make_cell(config, seed=seed)
        self.config = self.cell.config
        self.seed = int(seed)
        self.time_scale = float(time_scale)
        margin = self.config.sim.servo_offset_max_deg + 1.0
        self.limit_margin_deg = float(margin if limit_margin_deg is None else limit_margin_deg)
        self.http_port = int(http_port)
        self.channels = tuple(self.config.servos[n].channel for n in JOINTS)
        self.gripper_channel = int(self.config.gripper.channel)
        self.board = _TwinBoard(self, time_scale=self.time_scale)
        self._lock = threading.RLock()
        self._counts = _Counts()
        self._applied: tuple[int, ...] | None = None
        self._refused_target: tuple[int, ...] | None = None
        self._label = "scene 0"
        self._grasped = False
        self._server: Any = None
        self._server_thread: threading.Thread | None = None
        self.port: str | None = None
        self.camera: str | None = None

    # -- lifetime --------------------------------------------------------------------
    def start(self) -> Twin:
        """Serve the board on a pty and the camera over HTTP; returns self."""
        from http.server import ThreadingHTTPServer

        if self.port is not None:
            return self
        self.port = self.board.serve_pty()
        handler = _handler_for(self)
        try:
            self._server = ThreadingHTTPServer(("127.0.0.1", self.http_port), handler)
        except OSError as exc:
            self.board.close()
            raise EmpirobotError(
                f"the twin's camera cannot listen on 127.0.0.1:{self.http_port}: {exc}"
            ) from None
        self._server.daemon_threads = True
        host, port = self._server.server_address[:2]
        self.camera = f"http://{host}:{port}/frame.png"
        self._server_thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._server_thread.start()
        return self

    def close(self) -> None:
        """Stop serving (board and camera); safe to call twice."""
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None
        if self._server_thread is not None:
            self._server_thread.join(timeout=2.0)
            self._server_thread = None
        self.board.close()

    def __enter__(self) -> Twin:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the person's side -------------------------------------------------------------
    def lay_out(self, label: str = "", seed: int | None = None) -> None:
        """Lay out a new scene (what a person does when asked to lay parts A and B apart):
        the previous scene's outcome is recorded by the truth; the arm stays where the board
        has it. seed: the scene's seed (None = the next one of the cell's own stream)."""
        with self._lock:
            self._end_scene()
            self.cell.reset(seed)
            self._applied = None  # the reset moved the cell's arm home: sync it again
            self._sync()
            self._label = label or f"scene {len(self._counts.scenes) + 1}"
            self._grasped = False

    def report(self) -> TwinReport:
        """The counts so far; the scene in front of the arm is included as it is now."""
        with self._lock:
            c = self._counts
            scenes = list(c.scenes)
            if self._label:
                scenes.append(self._outcome())
            return TwinReport(
                lines=c.lines,
                moves=c.moves,
                out_of_limits=c.out_of_limits,
                examples=tuple(c.examples),
                refused=c.refused,
                refusals=tuple(c.refusals),
                faults=tuple(c.faults),
                stops=len(self.board.stops),
                frames=c.frames,
                scenes=tuple(scenes),
                limit_margin_deg=self.limit_margin_deg,
            )

    def frame(self) -> np.ndarray:
        """The camera's frame now (after syncing the arm to the board), BGR uint8."""
        with self._lock:
            self._sync()
            self._counts.frames += 1
            return self.cell.camera.capture()

    # -- the board's side --------------------------------------------------------------
    def _outcome(self) -> SceneOutcome:
        return SceneOutcome(self._label, bool(self.cell.truth.assembled()), self._grasped)

    def _end_scene(self) -> None:
        if self._label:
            self._counts.scenes.append(self._outcome())
        self._label = ""

    def _after_line(self, text: str) -> None:
        with self._lock:
            self._counts.lines += 1
            if "#" in text and "P" in text.upper():
                self._counts.moves += 1
                self._check_move(text)
            try:
                self._sync()
            except Exception as exc:  # the board must answer whatever the cell does
                self._counts.faults.append(f"{text.strip()}: {type(exc).__name__}: {exc}")

    def _check_move(self, text: str) -> None:
        """Count a group move any of whose targets is outside the limits (+ margin)."""
        import re

        from empirobot.config import JOINTS
        from empirobot.robot.servo import pulse_to_angle

        why: list[str] = []
        nominal = self.config.servo_list()
        limits = self.config.arm.limits_deg
        g = self.config.gripper
        for ch_s, p_s in re.findall(r"#\s*(\d+)\s*P\s*(-?\d+)", text, flags=re.IGNORECASE):
            ch, p = int(ch_s), int(p_s)
            if not 500 <= p <= 2500:
                why.append(f"channel {ch} {p} us is outside 500..2500 us")
            elif ch in self.channels:
                j = self.channels.index(ch)
                a = pulse_to_angle(p, nominal[j])
                lo, hi = limits[j]
                m = self.limit_margin_deg
                if not lo - m <= a <= hi + m:
                    why.append(f"{JOINTS[j]} {a:.1f} deg is beyond its limits [{lo:g}, {hi:g}]")
            elif ch == self.gripper_channel:
                lo_g, hi_g = sorted((g.open_us, g.closed_us))
                if not lo_g - 20 <= p <= hi_g + 20:
                    why.append(f"gripper {p} us is outside {lo_g}..{hi_g} us")
        if why:
            self._counts.out_of_limits += 1
            if len(self._counts.examples) < MAX_EXAMPLES:
                self._counts.examples.append(f"{text.strip()}: " + "; ".join(why))

    def _sync(self) -> None:
        """Drive the cell's arm and gripper with the pulses the board's servos are at now."""
        from empirobot.errors import MoveRefused

        arm = self.cell.arm
        board = self.board
        now = [board.pulse(c) for c in self.channels]
        if any(now):
            held = arm.pulses()
            target = tuple(int(p) if p > 0 else int(h) for p, h in zip(now, held, strict=True))
            if target != self._applied and target != self._refused_target:
                try:
                    arm.move_pulses(np.array(target))
                    self._applied = target
                    self._refused_target = None
                except (MoveRefused, ValueError) as exc:
                    self._counts.refused += 1
                    self._refused_target = target
                    if len(self._counts.refusals) < MAX_EXAMPLES:
                        self._counts.refusals.append(f"{list(target)} us: {exc}")
                    self._to_contact(np.array(held, float), np.array(target, float))
        gp = board.pulse(self.gripper_channel)
        if gp > 0:
            g = self.config.gripper
            closed = abs(gp - g.closed_us) < abs(gp - g.open_us)
            if closed != bool(arm.gripper_closed):
                arm.grip(closed)
        if self.cell.truth.holding:
            self._grasped = True

    def _to_contact(self, start: np.ndarray, target: np.ndarray) -> None:
        """A move the cell refuses (into the table) goes as far as it can: the arm stops
        where it (or the part it holds) touches the table, as a real arm's servos stall
        there. The furthest pulses on the way from `start` to `target` (4,) us the cell
        accepts, found by bisection to 1/256 of the way."""
        from empirobot.errors import MoveRefused

        lo, hi = 0.0, 1.0
        for _ in range(8):
            mid = (lo + hi) / 2.0
            try:
                self.cell.arm.move_pulses(np.rint(start + mid * (target - start)))
                lo = mid
            except (MoveRefused, ValueError):
                hi = mid
        if lo > 0.0:
            with contextlib.suppress(MoveRefused, ValueError):
                self.cell.arm.move_pulses(np.rint(start + lo * (target - start)))


def _handler_for(twin: Twin) -> type:
    from http.server import BaseHTTPRequestHandler

    class Handler(BaseHTTPRequestHandler):
        server_version = "empirobot-twin"

        def do_GET(self) -> None:
            if self.path.split("?")[0] not in ("/frame.png", "/"):
                self.send_error(404, "the twin serves /frame.png")
                return
            import cv2

            ok, png = cv2.imencode(".png", twin.frame())
            if not ok:  # pragma: no cover - a uint8 BGR frame always encodes
                self.send_error(500, "could not encode the frame")
                return
            body = png.tobytes()
            self.send_response(200)
            self.send_header("Content-Type", "image/png")
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            with contextlib.suppress(OSError):
                self.wfile.write(body)

        def do_POST(self) -> None:
            if self.path.split("?")[0] != "/scene":
                self.send_error(404, "POST /scene lays out a new scene")
                return
            twin.lay_out()
            body = b"new scene\n"
            self.send_response(200)
            self.send_header("Content-Type", "text/plain")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format: str, *args: Any) -> None:
            pass  # quiet: the twin's terminal shows its own report

    return Handler


def twin_session(
    twin: Twin,
    con: Any,
    lines: Any,
    link: Path | None = None,
    rehearse_in: Path | None = None,
    episodes: int = 20,
    teach_scenes: int = 6,
) -> None:
    """`empirobot twin` on a started twin: say its port and camera on the rich console
    `con`, then either rehearse (`rehearse_in`: empirobot.hardware.rehearsal.rehearse in
    that folder, and its summary) or attend a person: each line of the stream `lines` lays
    out a new scene, q stops; at its end the twin serves on while `lines` is not a
    terminal (a service, until a signal). Ctrl-C ends either; the twin's report is said at
    the end. With `link`, that path is made a symlink to the pty first (replacing what was
    there) and removed last."""
    import os
    import time

    from rich.markup import escape

    from empirobot.robot.keys import is_tty

    def say(text: str) -> None:
        con.print(escape(text), soft_wrap=True)

    if link is not None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(link)
        os.symlink(twin.port, link)
    say(f"twin of the simulated cell (seed {twin.seed}, profile {twin.config.sim.profile})")
    say(f"serial port: {twin.port}" + (f" (also {link})" if link else ""))
    say(f"camera: {twin.camera}")
    try:
        if rehearse_in is not None:
            from empirobot.hardware.rehearsal import rehearse

            result = rehearse(
                twin, rehearse_in, episodes=episodes, teach_scenes=teach_scenes, say=say
            )
            say(result.summary())
        else:
            say(
                f"  empirobot doctor --port {twin.port} --camera {twin.camera}\n"
                "Enter here: lay out a new scene (as you would move the parts); "
                "q or Ctrl-C: stop and report"
            )
            for line in lines:
                if line.strip() == "q":
                    break
                twin.lay_out()
                say("new scene laid out")
            else:
                while not is_tty(lines):
                    time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        for line in twin.report().lines_text():
            say(line)
        if link is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(link)
