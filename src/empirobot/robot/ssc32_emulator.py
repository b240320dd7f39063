"""A fake SSC-32 board for tests and demos without hardware.

`FakeSSC32` speaks the board's protocol (see empirobot.robot.ssc32): group moves take the
commanded time (the larger of T and |dpw| / S per servo; a channel's first move jumps),
``Q`` answers ``+`` while a move runs and ``.`` after, ``QP`` answers the current pulses
(one byte = us / 10), ``VER`` a version string, ``STOP`` freezes a servo where it is.

Modes: ``"normal"``; ``"slow"`` (moves take `slow_factor` times longer and every answer is
late by `reply_delay_s`); ``"dead"`` (reads everything, never answers, never moves);
``"garbled"`` (answers noise).

Two ways to connect an SSC32Arm to it:
- `serve_pty()` serves the slave side of a pseudo-terminal from a thread and returns its
  path, e.g. ``/dev/pts/7``: a real pyserial port (POSIX only);
- `connection()` returns an in-process serial-like object (write/read/timeout), no OS port.
"""

from __future__ import annotations

import contextlib
import os
import re
import select
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

MODES: tuple[str, ...] = ("normal", "slow", "dead", "garbled")

_TOKEN = re.compile(
    rb"\s*(?:(VER)|STOP\s*(\d+)|QP\s*(\d+)|(Q)|#\s*(\d+)|P\s*(-?\d+)|S\s*(\d+)|T\s*(\d+))",
    re.IGNORECASE,
)


@dataclass
class _Servo:
    start_us: float = 0.0
    target_us: float = 0.0
    t0: float = 0.0
    duration: float = 0.0

    def at(self, now: float) -> float:
        if self.duration <= 0 or now >= self.t0 + self.duration:
            return self.target_us
        f = max(0.0, (now - self.t0) / self.duration)
        return self.start_us + f * (self.target_us - self.start_us)

    def moving(self, now: float) -> bool:
        return self.duration > 0 and now < self.t0 + self.duration


class FakeSSC32:
    """An emulated SSC-32 (32 channels, all off at power-up).

    mode: one of MODES; time_scale multiplies every move's duration (1.0 = as commanded);
    slow_factor, reply_delay_s: used in "slow" mode; clock: seconds, monotonic.
    `lines` records every command line received (str, without the CR); `on_line`, if
    given, is called with each.
    """

    def __init__(
        self,
        mode: str = "normal",
        *,
        version: str = "SSC32-V2.50USB",
        time_scale: float = 1.0,
        slow_factor: float = 3.0,
        reply_delay_s: float = 0.02,
        clock: Callable[[], float] = time.monotonic,
        on_line: Callable[[str], None] | None = None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.mode = mode
        self.version = version
        self.time_scale = float(time_scale)
        self.slow_factor = float(slow_factor)
        self.reply_delay_s = float(reply_delay_s)
        self.clock = clock
        self.on_line = on_line
        self.servos = [_Servo() for _ in range(32)]
        self.lines: list[str] = []
        self.stops: list[int] = []
        self._buf = b""
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop_event = threading.Event()
        self._fds: tuple[int, int] | None = None

    # -- state ---------------------------------------------------------------------
    def pulse(self, channel: int) -> int:
        """The current pulse width of `channel`, us (0 = off)."""
        return round(self.servos[channel].at(self.clock()))

    def moving(self) -> bool:
        """Whether any servo is still moving."""
        now = self.clock()
        return any(s.moving(now) for s in self.servos)

    # -- protocol ------------------------------------------------------------------
    def feed(self, data: bytes) -> bytes:
        """Take bytes from the host; return the board's answer to the complete lines."""
        with self._lock:
            self._buf += bytes(data)
            out = b""
            while True:
                i = self._buf.find(b"\r")
                if i < 0:
                    break
                line, self._buf = self._buf[:i], self._buf[i + 1 :]
                if b"\x1b" in line:  # ESC cancels the line on the real board
                    continue
                out += self._line(line.replace(b"\n", b""))
        if self.mode == "dead":
            return b""
        if out and self.mode == "slow":
            time.sleep(self.reply_delay_s)
        return out

    def _line(self, line: bytes) -> bytes:
        text = line.decode("ascii", "replace")
        self.lines.append(text)
        if self.on_line is not None:
            self.on_line(text)
        if self.mode == "dead":
            return b""
        now = self.clock()
        out = b""
        group: dict[int, dict[str, int]] = {}
        current: int | None = None
        time_ms: int | None = None
        pos = 0
        while pos < len(line):
            m = _TOKEN.match(line, pos)
            if m is None:
                pos += 1  # the real board ignores what it does not understand
                continue
            pos = m.end()
            ver, stop, qp, q, ch, p, s, t = m.groups()
            if ver:
                out += self.version.encode("ascii") + b"\r"
            elif stop is not None:
                c = int(stop)
                if c < 32:
                    srv = self.servos[c]
                    srv.start_us = srv.target_us = srv.at(now)
                    srv.duration = 0.0
                    self.stops.append(c)
            elif qp is not None:
                c = int(qp)
                out += bytes([min(255, self.pulse(c) // 10) if c < 32 else 0])
            elif q:
                out += b"+" if self.moving() else b"."
            elif ch is not None:
                current = int(ch)
                group.setdefault(current, {})
            elif p is not None and current is not None:
                group[current]["P"] = int(p)
            elif s is not None and current is not None:
                group[current]["S"] = int(s)
            elif t is not None:
                time_ms = int(t)
        if group:
            self._move(group, time_ms, now)
        if self.mode == "garbled" and out:
            out = b"\xff" + bytes((b ^ 0x5A) | 0x80 for b in out)
        return out

    def _move(self, group: dict[int, dict[str, int]], time_ms: int | None, now: float) -> None:
        cmds = {c: g for c, g in group.items() if c < 32 and "P" in g and 500 <= g["P"] <= 2500}
        duration = (time_ms or 0) / 1000.0
        for c, g in cmds.items():
            here = self.servos[c].at(now)
            if here > 0 and "S" in g and g["S"] > 0:
                duration = max(duration, abs(g["P"] - here) / g["S"])
        duration *= self.time_scale * (self.slow_factor if self.mode == "slow" else 1.0)
        for c, g in cmds.items():
            srv = self.servos[c]
            here = srv.at(now)
            srv.start_us, srv.target_us, srv.t0 = here, float(g["P"]), now
            srv.duration = duration if here > 0 else 0.0  # first move after power-up jumps

    # -- connections ---------------------------------------------------------------
    def connection(self, timeout: float = 0.5) -> FakeConnection:
        """An in-process serial-like object talking to this board."""
        return FakeConnection(self, timeout=timeout)

    def serve_pty(self) -> str:
        """Serve this board on a new pseudo-terminal from a daemon thread; returns the path of
        its slave side (open it with pyserial like a real port). Stop with `close()`."""
        import tty

        if self._thread is not None:
            raise RuntimeError("this FakeSSC32 already serves a pty")
        master, slave = os.openpty()
        tty.setraw(slave)
        self._fds = (master, slave)
        self._stop_event.clear()
        self._thread = threading.Thread(target=self._serve, args=(master,), daemon=True)
        self._thread.start()
        return os.ttyname(slave)

    def _serve(self, master: int) -> None:
        while not self._stop_event.is_set():
            try:
                ready, _, _ = select.select([master], [], [], 0.05)
                if not ready:
                    continue
                data = os.read(master, 4096)
            except OSError:
                time.sleep(0.05)
                continue
            reply = self.feed(data)
            if reply:
                with contextlib.suppress(OSError):
                    os.write(master, reply)

    def close(self) -> None:
        """Stop serving the pty (if any); safe to call twice."""
        self._stop_event.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._fds is not None:
            for fd in self._fds:
                with contextlib.suppress(OSError):
                    os.close(fd)
            self._fds = None

    def __enter__(self) -> FakeSSC32:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FakeConnection:
    """The subset of pyserial's Serial that SSC32Arm uses, wired to a FakeSSC32 in-process."""

    def __init__(self, board: FakeSSC32, *, timeout: float = 0.5) -> None:
        self.board = board
        self.timeout = timeout
        self.is_open = True
        self.port = "fake://ssc32"
        self._rx = bytearray()

    def write(self, data: bytes) -> int:
        if not self.is_open:
            raise OSError("FakeConnection is closed")
        self._rx += self.board.feed(data)
        return len(data)

    def flush(self) -> None:
        pass

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise OSError("FakeConnection is closed")
        if len(self._rx) == 0:
            time.sleep(self.timeout or 0.0)  # a dead board: the read times out
        out = bytes(self._rx[:size])
        del self._rx[:size]
        return out

    def read_until(self, expected: bytes = b"\n", size: int | None = None) -> bytes:
        out = bytearray()
        while size is None or len(out) < size:
            b = self.read(1)
            if not b:
                break
            out += b
            if out.endswith(expected):
                break
        return bytes(out)

    @property
    def in_waiting(self) -> int:
        return len(self._rx)

    def reset_input_buffer(self) -> None:
        self._rx.clear()

    def close(self) -> None:
        self.is_open = False


def main(argv: list[str] | None = None) -> None:
    """``python -m empirobot.robot.ssc32_emulator [--mode M] [--link PATH]``: serve a fake
    board on a pty, print its path (and make PATH a symlink to it), run until Ctrl-C."""
    import argparse

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--mode", choices=MODES, default="normal")
    ap.add_argument("--link", help="also make this path a symlink to the pty")
    ap.add_argument("--verbose", action="store_true", help="print every command received")
    args = ap.parse_args(argv)
    show = (lambda ln: print(f"  <- {ln}", flush=True)) if args.verbose else None
    board = FakeSSC32(args.mode, on_line=show)
    path = board.serve_pty()
    if args.link:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(args.link)
        os.symlink(path, args.link)
    print(f"fake SSC-32 ({args.mode}) on {path}", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        board.close()
        if args.link:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(args.link)


if __name__ == "__main__":
    main()
