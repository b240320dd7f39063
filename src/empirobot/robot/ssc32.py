"""The Lynxmotion SSC-32 / SSC-32U servo controller: its serial protocol and an Arm over it.

Protocol (ASCII, each command ends with a carriage return ``\\r``; the board never echoes):

- group move ``#<ch>P<pw>[S<spd>]#<ch>P<pw>... [T<ms>]\\r``: pulse widths in microseconds
  (500-2500), speed in us per second, time in milliseconds (<= 65535); all servos of a group
  start together and end together, after the longest of T and each servo's own |dpw| / S.
  A channel's first command after power-up jumps at once (the board does not know where
  the servo is).
- ``Q\\r`` -> ``.`` (the last move is done) or ``+`` (still moving).
- ``QP <ch> [QP <ch>...]\\r`` -> one byte per channel = pulse width / 10 (0 = channel off).
- ``VER\\r`` -> the firmware version, e.g. ``SSC32-V2.50USB\\r``.
- ``STOP <ch>\\r`` stops that servo where it is now.

The ``*_command`` functions build bytes and the ``parse_*`` functions read replies; both are
pure and raise `SSC32ReplyError` (an EmpirobotError) on a reply the board would not give.
`SSC32Arm` is the Arm (empirobot.robot.interfaces) over a pyserial port.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError

PULSE_MIN_US = 500
PULSE_MAX_US = 2500
N_CHANNELS = 32
MAX_TIME_MS = 65535
MAX_SPEED_US_S = 65535
BAUD_RATES: tuple[int, ...] = (2400, 9600, 38400, 115200)
DEFAULT_BAUD = 9600
CR = b"\r"


class SSC32Error(EmpirobotError):
    """Something went wrong talking to the SSC-32 board."""


class SSC32ReplyError(SSC32Error):
    """The board answered something it never answers (noise, wrong baud rate, another device)."""


class SSC32TimeoutError(SSC32Error):
    """The board did not answer, or a move did not finish, in time."""


# --------------------------------------------------------------------------- commands


def _check_channel(ch: Any) -> int:
    if isinstance(ch, bool) or not isinstance(ch, int | np.integer):
        raise TypeError(f"SSC-32 channel must be an int, got {ch!r}")
    if not 0 <= int(ch) < N_CHANNELS:
        raise ValueError(f"SSC-32 channel must be in 0..{N_CHANNELS - 1}, got {ch}")
    return int(ch)


def check_pulse(pulse_us: Any, *, channel: int | None = None) -> int:
    """`pulse_us` as an int in 500..2500 microseconds; ValueError naming the channel otherwise."""
    where = f" on channel {channel}" if channel is not None else ""
    try:
        value = float(pulse_us)
    except (TypeError, ValueError):
        raise TypeError(f"pulse width{where} must be a number, got {pulse_us!r}") from None
    if not np.isfinite(value) or value != round(value):
        raise ValueError(f"pulse width{where} must be a whole number of us, got {pulse_us!r}")
    if not PULSE_MIN_US <= value <= PULSE_MAX_US:
        raise ValueError(
            f"pulse width{where} {int(value)} us is outside the SSC-32 range "
            f"{PULSE_MIN_US}..{PULSE_MAX_US} us"
        )
    return int(value)


def move_command(
    pulses: Mapping[int, int],
    *,
    time_ms: int | None = None,
    speeds: Mapping[int, int] | None = None,
) -> bytes:
    """A group move ``#<ch>P<pw>[S<spd>]...[T<ms>]\\r``.

    pulses: channel -> pulse width, us (500..2500); speeds: channel -> us/s (optional, per
    channel); time_ms: travel time of the whole group, ms (0..65535, optional). Channels are
    written in ascending order. Raises ValueError/TypeError on anything out of range.
    """
    if not pulses:
        raise ValueError("a group move needs at least one channel")
    speeds = dict(speeds or {})
    unknown = set(speeds) - set(pulses)
    if unknown:
        raise ValueError(f"speeds given for channels without a pulse: {sorted(unknown)}")
    parts: list[str] = []
    for ch in sorted(pulses):
        c = _check_channel(ch)
        pw = check_pulse(pulses[ch], channel=c)
        part = f"#{c}P{pw}"
        if c in speeds:
            spd = int(speeds[c])
            if not 1 <= spd <= MAX_SPEED_US_S:
                raise ValueError(
                    f"speed on channel {c} must be 1..{MAX_SPEED_US_S} us/s, got {spd}"
                )
            part += f"S{spd}"
        parts.append(part)
    if time_ms is not None:
        t = int(time_ms)
        if t != time_ms or not 0 <= t <= MAX_TIME_MS:
            raise ValueError(f"move time must be a whole number 0..{MAX_TIME_MS} ms, got {time_ms}")
        parts.append(f"T{t}")
    return "".join(parts).encode("ascii") + CR


def query_movement_command() -> bytes:
    """``Q\\r``: is the last move still going?"""
    return b"Q" + CR


def query_pulse_command(channels: Iterable[int]) -> bytes:
    """``QP <ch> QP <ch> ...\\r``: the current pulse width of each channel (one byte each)."""
    chans = [_check_channel(c) for c in channels]
    if not chans:
        raise ValueError("query_pulse_command needs at least one channel")
    return " ".join(f"QP {c}" for c in chans).encode("ascii") + CR


def version_command() -> bytes:
    """``VER\\r``: the firmware version string."""
    return b"VER" + CR


def stop_command(channels: Iterable[int]) -> bytes:
    """``STOP <ch>\\r`` for each channel: the servo stops where it is now."""
    chans = [_check_channel(c) for c in channels]
    if not chans:
        raise ValueError("stop_command needs at least one channel")
    return b"".join(f"STOP {c}".encode("ascii") + CR for c in chans)


# --------------------------------------------------------------------------- replies


def _show(reply: bytes) -> str:
    return repr(bytes(reply)) if len(reply) <= 40 else repr(bytes(reply[:40])) + "..."


def parse_movement_reply(reply: bytes) -> bool:
    """The reply to ``Q``: True while moving (``+``), False when done (``.``).

    Raises SSC32TimeoutError on no reply, SSC32ReplyError on anything else.
    """
    if len(reply) == 0:
        raise SSC32TimeoutError("the SSC-32 did not answer the movement query (Q)")
    if reply == b"+":
        return True
    if reply == b".":
        return False
    raise SSC32ReplyError(
        f"the SSC-32 answered {_show(reply)} to the movement query Q (expected '.' or '+'): "
        "wrong baud rate, noise on the line, or not an SSC-32 on this port"
    )


def parse_pulse_reply(reply: bytes, channels: Sequence[int]) -> dict[int, int]:
    """The reply to ``QP``: channel -> pulse width, us (byte * 10; 0 = channel off).

    A byte other than 0 or 50..250 (500..2500 us), or the wrong number of bytes, raises.
    """
    chans = [_check_channel(c) for c in channels]
    if len(reply) == 0:
        raise SSC32TimeoutError("the SSC-32 did not answer the pulse query (QP)")
    if len(reply) != len(chans):
        raise SSC32ReplyError(
            f"the SSC-32 answered {len(reply)} byte(s) {_show(reply)} to a pulse query of "
            f"{len(chans)} channel(s)"
        )
    out: dict[int, int] = {}
    for ch, b in zip(chans, reply, strict=True):
        if b != 0 and not PULSE_MIN_US // 10 <= b <= PULSE_MAX_US // 10:
            raise SSC32ReplyError(
                f"the SSC-32 reported pulse {b * 10} us on channel {ch}, outside "
                f"{PULSE_MIN_US}..{PULSE_MAX_US} us: garbled reply {_show(reply)}"
            )
        out[ch] = int(b) * 10
    return out


_VERSION_RE = re.compile(rb"^[\x20-\x7e]+$")


def parse_version_reply(reply: bytes) -> str:
    """The reply to ``VER`` (one line of printable ASCII, CR/LF stripped), e.g. 'SSC32-V2.50USB'."""
    text = bytes(reply).strip(b"\r\n")
    if len(text) == 0:
        raise SSC32TimeoutError("the SSC-32 did not answer the version query (VER)")
    if not _VERSION_RE.match(text):
        raise SSC32ReplyError(
            f"the SSC-32 answered {_show(reply)} to VER: not a version string (wrong baud rate "
            "or noise on the line)"
        )
    return text.decode("ascii")


# --------------------------------------------------------------------------- timing


def move_duration_s(
    start_deg: np.ndarray, target_deg: np.ndarray, seconds: float, max_speed_deg_s: np.ndarray
) -> float:
    """Travel time of a joint move, s: `seconds`, stretched so that no joint goes faster than
    its `max_speed_deg_s` (shape (4,), degrees per second; inf = no limit)."""
    if not np.isfinite(seconds) or seconds < 0:
        raise ValueError(f"seconds must be a finite number >= 0, got {seconds}")
    d = np.abs(np.asarray(target_deg, float) - np.asarray(start_deg, float))
    vmax = np.asarray(max_speed_deg_s, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(d > 0, d / vmax, 0.0)
    return float(max(seconds, float(np.max(need, initial=0.0))))


def _monotonic() -> float:
    return time.monotonic()
