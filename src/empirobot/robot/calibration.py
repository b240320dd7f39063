"""Servo calibration by a person: jog each joint to 0 deg and to a second known angle.

For each joint the person jogs its servo with + / - (20 us, f fine 2 us, c coarse) until
the joint is at 0 deg (Enter), then at the reference angle (+45 deg, or the nearest of
-45, +-30, +-15 deg that cell.toml's limits allow); the two pulses give the servo model
``pulse_us = centre_us + sign * us_per_deg * angle_deg`` (empirobot.robot.servo) with
``centre_us = p0``, ``us_per_deg = |p2 - p0| / |a2|``. Every jog stays within the joint's
limits through the current calibration (`SSC32Arm.pulse_window`), or within a pulse range
the user gave explicitly.

`calibration_fixes` checks home and the limits against a new calibration (each must need
a pulse within 500..2500 us) and says what to change; `write_calibration` updates the
[servos.*] tables of cell.toml in place, keeping its comments and layout (tomlkit).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from empirobot.errors import EmpirobotError
from empirobot.robot.keys import LINE_END

REFERENCE_ANGLES_DEG: tuple[float, ...] = (45.0, -45.0, 30.0, -30.0, 15.0, -15.0)
# the elbow is calibrated with the forearm raised (+45 deg with the upper arm near vertical
# puts the gripper a few mm above the table); the other joints at +45 deg
PREFER_NEGATIVE: frozenset[str] = frozenset({"elbow"})
FINE_US, COARSE_US = 2, 20

CAL_HINTS = {
    "base": "the arm points straight ahead (along the table's middle)",
    "shoulder": "the upper arm is vertical",
    "elbow": "the forearm is horizontal (at right angles to the upper arm)",
    "wrist": "the gripper is in line with the forearm",
}
# (positive angle, negative angle) descriptions of the reference pose, {a} = |angle|
CAL_HINTS_REF = {
    "base": (
        "turned {a:g} deg counter-clockwise, seen from above",
        "turned {a:g} deg clockwise, seen from above",
    ),
    "shoulder": (
        "the upper arm leans {a:g} deg forward, toward the table",
        "the upper arm leans {a:g} deg back, away from the table",
    ),
    "elbow": (
        "the forearm points {a:g} deg down from its 0 deg pose",
        "the forearm points {a:g} deg up from its 0 deg pose",
    ),
    "wrist": (
        "the gripper points {a:g} deg down from the forearm's line",
        "the gripper points {a:g} deg up from the forearm's line",
    ),
}


class CalibrationAbandoned(EmpirobotError):
    """The person pressed q during the calibration: nothing is written."""


def reference_angle(limits_deg: tuple[float, float], *, negative: bool = False) -> float | None:
    """The second calibration angle, deg: +45 if the joint's limits allow it, else the
    first of -45, +-30, +-15 within them (-45 first when `negative`); None when the limits
    leave no room for 0 deg and 15 deg either way."""
    lo, hi = float(limits_deg[0]), float(limits_deg[1])
    if not lo <= 0.0 <= hi:
        return None
    for a in REFERENCE_ANGLES_DEG:
        a = -a if negative else a
        if lo <= a <= hi:
            return a
    return None


def jog_pulse(
    arm: Any,
    ch: int,
    start: int,
    window: tuple[int, int],
    keys: Iterator[str],
    con: Any,
    prompt: str,
    windows: Mapping[int, tuple[int, int]] | None = None,
) -> int | None:
    """Jog channel `ch` from `start` us (clipped into `window`) with + - (f/c fine 2 us /
    coarse 20 us) until Enter or r; returns the pulse, None for s (skip). A step that would
    leave `window` (lo, hi us) is not sent. q raises CalibrationAbandoned."""
    lo, hi = window
    pulse, step = int(min(hi, max(lo, start))), COARSE_US
    arm.move_pulses({ch: pulse}, seconds=1.5, windows=windows)
    con.print(
        f"{prompt}\n  channel {ch} at {pulse} us (jog within {lo}..{hi} us: +/- {step} us, "
        "f/c fine/coarse, Enter record, s skip, q quit)",
        soft_wrap=True,
    )
    for key in keys:
        if key == LINE_END:
            continue
        if key in ("\n", "r"):
            return pulse
        if key == "s":
            return None
        if key == "q":
            raise CalibrationAbandoned("calibration abandoned, cell.toml not changed")
        if key in ("f", "c"):
            step = FINE_US if key == "f" else COARSE_US
            con.print(f"  step {step} us", soft_wrap=True)
            continue
        if key in ("+", "=", "-", "_"):
            new = pulse + (step if key in ("+", "=") else -step)
            if not lo <= new <= hi:
                con.print(f"  {new} us is outside {lo}..{hi} us: not moved", soft_wrap=True)
                continue
            from empirobot.robot.ssc32 import SSC32LimitError

            try:
                arm.move_pulses({ch: new}, seconds=0.2, windows=windows)
            except SSC32LimitError as exc:  # e.g. into the table: nothing was sent
                con.print(f"  {new} us refused, not moved: {exc}", soft_wrap=True)
                continue
            pulse = new
            con.print(f"  channel {ch} at {pulse} us", soft_wrap=True)
    return None  # pragma: no cover - the key iterator never ends


def calibrate_joints(
    arm: Any,
    config: Any,
    keys: Iterator[str],
    con: Any,
    *,
    jog_range_us: tuple[int, int] | None = None,
) -> dict[str, Any]:
    """Step through the joints: record the pulse at 0 deg and at the reference angle of
    each; returns the joint -> ServoCalibration of the joints calibrated (skipped ones are
    left out). jog_range_us: a pulse range (lo, hi) the user confirmed for every joint
    instead of its limits."""
    from empirobot.config import JOINTS
    from empirobot.robot.servo import angle_to_pulse

    new: dict[str, Any] = {}
    for i, name in enumerate(JOINTS):
        cal = config.servos[name]
        ch = cal.channel
        con.print(f"\n[bold]joint {i + 1}/4: {name}[/] (channel {ch})", soft_wrap=True)
        limits = tuple(config.arm.limits_deg[i])
        a2 = reference_angle(limits, negative=name in PREFER_NEGATIVE)
        if a2 is None:
            con.print(
                f"  {name}: limits {list(limits)} leave no room for 0 and 15 deg: skipped",
                soft_wrap=True,
            )
            continue
        windows = {ch: jog_range_us} if jog_range_us is not None else None
        window = jog_range_us if jog_range_us is not None else arm.pulse_window(ch)
        try:
            start = angle_to_pulse(0.0, cal)
        except EmpirobotError:
            start = (window[0] + window[1]) // 2
        home = config.arm.home_deg[i]
        step = (arm, ch, window, keys, con, windows, name, cal, home)
        p0 = _jog_or_skip(*step, start, f"  jog until {name} is at 0 deg: {CAL_HINTS[name]}")
        if p0 is None:
            continue
        guess = round(p0 + cal.sign * cal.us_per_deg * a2)
        hint = CAL_HINTS_REF[name][0 if a2 > 0 else 1].format(a=abs(a2))
        p2 = _jog_or_skip(*step, guess, f"  now jog until {name} is at {a2:+g} deg: {hint}")
        if p2 is None:
            continue
        gain = abs(p2 - p0) / abs(a2)
        if gain < 2.0:
            raise EmpirobotError(
                f"{name}: 0 deg at {p0} us and {a2:+g} deg at {p2} us are too close "
                f"({gain:.2f} us/deg); calibrate again"
            )
        sign = 1 if (p2 - p0) * a2 > 0 else -1
        new[name] = replace(cal, centre_us=float(p0), us_per_deg=gain, sign=sign, offset_deg=0.0)
        _back_home(arm, ch, window, windows, new[name], config.arm.home_deg[i])
        con.print(
            f"  {name}: centre {p0} us, {gain:.3f} us/deg, sign {sign:+d} "
            f"(was {cal.centre_us:g} us, {cal.us_per_deg:.3f} us/deg, sign {cal.sign:+d})",
            soft_wrap=True,
        )
    return new


def _jog_or_skip(
    arm: Any, ch: int, window: Any, keys: Any, con: Any, windows: Any, name: str, cal: Any,
    home_deg: float, start: int, prompt: str,
) -> int | None:  # fmt: skip
    """The pulse the person jogs joint ``name`` to (from ``start``), or None when they skip
    it: then its calibration is kept and it goes back home."""
    p = jog_pulse(arm, ch, start, window, keys, con, prompt, windows)
    if p is None:
        con.print(f"  {name} skipped: calibration kept", soft_wrap=True)
        _back_home(arm, ch, window, windows, cal, home_deg)
    return p


def _back_home(
    arm: Any, ch: int, window: tuple[int, int], windows: Any, cal: Any, home_deg: float
) -> None:
    """The joint just calibrated (or skipped) back to its home angle (through `cal`, kept
    within the jog window), so the next joint is calibrated with the others at home."""
    p = round(cal.centre_us + cal.sign * cal.us_per_deg * (home_deg + cal.offset_deg))
    arm.move_pulses({ch: int(min(window[1], max(window[0], p)))}, seconds=1.0, windows=windows)


def _reachable_deg(cal: Any) -> tuple[float, float]:
    """The joint angles (lo, hi), deg, that 500..2500 us reach under calibration `cal`."""
    from empirobot.robot.servo import PULSE_MAX_US, PULSE_MIN_US, pulse_to_angle

    ends = sorted(pulse_to_angle(p, cal) for p in (PULSE_MIN_US, PULSE_MAX_US))
    return ends[0], ends[1]


def calibration_fixes(config: Any) -> tuple[list[str], Any]:
    """What to change in cell.toml so that home and both limits of every joint need a
    pulse within 500..2500 us under `config`'s servo calibration: (one line per change, the
    [arm] geometry with the changes made); ([], config.arm) when nothing needs changing."""
    import math

    from empirobot.config import JOINTS
    from empirobot.robot.servo import PulseRangeError, angle_to_pulse

    lines: list[str] = []
    limits = [list(lim) for lim in config.arm.limits_deg]
    home = list(config.arm.home_deg)
    for i, name in enumerate(JOINTS):
        cal = config.servos[name]
        r_lo, r_hi = _reachable_deg(cal)
        r_lo, r_hi = math.ceil(r_lo * 10) / 10, math.floor(r_hi * 10) / 10
        for what, angle in (("limits_deg", limits[i][0]), ("limits_deg", limits[i][1])):
            try:
                angle_to_pulse(angle, cal)
            except PulseRangeError:
                pulse = round(cal.centre_us + cal.sign * cal.us_per_deg * (angle + cal.offset_deg))
                new = [max(limits[i][0], r_lo), min(limits[i][1], r_hi)]
                lines.append(
                    f"{name}: {what} {angle:g} deg needs {pulse} us under the new calibration, "
                    f"outside 500..2500 us: set [arm] limits_deg ({name}) to [{new[0]:g}, "
                    f"{new[1]:g}]"
                )
                limits[i] = new
        try:
            angle_to_pulse(home[i], cal)
        except PulseRangeError:
            h = home[i]
            pulse = round(cal.centre_us + cal.sign * cal.us_per_deg * (h + cal.offset_deg))
            new_h = min(max(h, limits[i][0], r_lo), limits[i][1], r_hi)
            lines.append(
                f"{name}: home_deg {h:g} deg needs {pulse} us under the new calibration, outside "
                f"500..2500 us: set [arm] home_deg ({name}) to {new_h:g}"
            )
            home[i] = new_h
    if not lines:
        return [], config.arm
    arm = replace(
        config.arm,
        limits_deg=tuple((float(lo), float(hi)) for lo, hi in limits),
        home_deg=tuple(float(h) for h in home),
    )
    return lines, arm


def write_calibration(path: Path, config: Any, servos: Mapping[str, Any], arm: Any = None) -> Path:
    """Write the joint servo tables `servos` (joint -> ServoCalibration), and with `arm` (an
    ArmGeometry) its limits_deg and home_deg, into cell.toml at `path`, atomically: an
    existing file keeps its comments, order and other values (tomlkit); a missing one is
    written whole from `config`. Returns the path."""
    import tomllib
    from dataclasses import fields

    from empirobot.config import cell_config_from_dict, cell_config_to_toml, save_cell_config
    from empirobot.modelfile import atomic_write_text

    full = config.with_servos({**config.servos, **servos})
    if arm is not None:
        full = replace(full, arm=arm)
    if not path.exists():
        return save_cell_config(path, full)
    try:
        import tomlkit
    except ImportError:
        raise EmpirobotError(
            "writing the calibration into an existing cell.toml needs tomlkit (it keeps the "
            "file's comments): pip install empirobot[arm]"
        ) from None
    doc = tomlkit.parse(path.read_text(encoding="utf-8"))
    table = doc.get("servos")
    if table is None:  # pragma: no cover - load_cell_config refuses such a file before
        return atomic_write_text(path, cell_config_to_toml(full))
    for name, cal in servos.items():
        for f in fields(cal):
            value = getattr(cal, f.name)
            table[name][f.name] = float(value) if isinstance(value, float) else value
    if arm is not None:
        doc["arm"]["limits_deg"] = [[float(lo), float(hi)] for lo, hi in arm.limits_deg]
        doc["arm"]["home_deg"] = [float(h) for h in arm.home_deg]
    text = tomlkit.dumps(doc)
    cell_config_from_dict(tomllib.loads(text), source=str(path))  # reads back, or raises
    return atomic_write_text(path, text)


def parse_jog_range(text: str | None) -> tuple[int, int] | None:
    """`--jog-range LO,HI` (us) as (lo, hi), None without it; one EmpirobotError when it is
    not two integers with PULSE_MIN_US <= LO < HI <= PULSE_MAX_US."""
    from empirobot.robot.ssc32 import PULSE_MAX_US, PULSE_MIN_US

    if text is None:
        return None
    try:
        lo, hi = (int(v) for v in text.split(","))
    except ValueError:
        raise EmpirobotError(
            f"--jog-range: expected LO,HI in us (e.g. 900,2100), got {text!r}"
        ) from None
    if not PULSE_MIN_US <= lo < hi <= PULSE_MAX_US:
        raise EmpirobotError(
            f"--jog-range: {lo},{hi} must satisfy {PULSE_MIN_US} <= LO < HI <= {PULSE_MAX_US}"
        )
    return lo, hi


def calibration_session(
    arm: Any,
    config: Any,
    cell: Path,
    keys: Iterator[str],
    con: Any,
    *,
    port: str,
    jog_range_us: tuple[int, int] | None = None,
) -> dict[str, Any]:
    """`empirobot calibrate` on a made SSC32Arm (`config`: cell.toml's, or the default cell
    when `cell` does not exist yet, which is said): open it, go home, `calibrate_joints`, home,
    close; then, when the new calibration puts home or a limit beyond 500..2500 us
    (`calibration_fixes`), ask whether to change them too (key y), and `write_calibration`
    into `cell`. `con`: a rich console (what the person reads; keys from `keys`). Returns
    the joints calibrated (nothing is written when every joint was skipped; q raises
    CalibrationAbandoned and nothing is written)."""
    from rich.markup import escape

    from empirobot.robot.safety import stopping

    where = escape(str(cell))
    if not cell.exists():
        con.print(f"{where} does not exist: starting from the default cell")
    if jog_range_us is not None:
        con.print(
            f"jogging every joint within {jog_range_us[0]}..{jog_range_us[1]} us, beyond "
            "cell.toml's limits as you asked: keep clear of the arm"
        )
    try:
        with stopping(arm):
            arm.open()
            con.print(f"SSC-32 on {escape(port)}: {escape(str(arm.version_))}")
            con.print("Going home first.")
            arm.home()
            servos = calibrate_joints(arm, config, keys, con, jog_range_us=jog_range_us)
            arm.home()
    finally:
        arm.close()
    if not servos:
        con.print(f"every joint was skipped: {where} not changed")
        return servos
    fixes, arm_fixed = calibration_fixes(config.with_servos({**config.servos, **servos}))
    apply = False
    if fixes:
        con.print(f"with this calibration, {where} needs changes before teach:")
        for line in fixes:
            con.print(f"  {escape(line)}", soft_wrap=True)
        con.print("y: make these changes too; any other key: leave them to you")
        apply = next(k for k in keys if k != LINE_END) == "y"
    write_calibration(cell, config, servos, arm_fixed if apply else None)
    con.print(f"wrote the calibration of {', '.join(servos)} to {where}")
    if fixes and not apply:
        con.print(f"change home and the limits in {where} as above before teach")
    elif fixes:
        con.print(escape("and the changes to [arm] home_deg / limits_deg above"))
    return servos
