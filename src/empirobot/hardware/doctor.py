"""`empirobot doctor`'s checks: the board, the camera and the data folder, each a list of
`Check` (name, ok: True / False / None for a note, detail) that says what is wrong and what
to do. The board check moves only the base, 3 deg, within its limits, and back.
`report_lines` renders the checks for the console; `ask_from` is the salvage's question
put to a person on a stream.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TextIO


@dataclass(frozen=True)
class Check:
    """One line of the doctor's report."""

    name: str
    ok: bool | None  # None: skipped
    detail: str


def doctor_board(arm: Any) -> list[Check]:
    """Board checks: version, servo pulses, a small safe move of the base and back (a
    Ctrl-C or a signal meanwhile sends STOP to the arm, empirobot.robot.safety)."""

    from empirobot.robot.safety import stopping

    with stopping(arm):
        return _board_checks(arm)


def _board_checks(arm: Any) -> list[Check]:
    from empirobot.config import JOINTS
    from empirobot.errors import EmpirobotError

    checks: list[Check] = []
    try:
        arm.open()
    except EmpirobotError as exc:
        return [Check("board", False, str(exc))]
    checks.append(Check("board answers VER", True, str(arm.version_)))
    try:
        pulses = arm.read_pulses()
        off = [n for n, c in zip(JOINTS, arm.channels, strict=True) if pulses[c] == 0]
        shown = ", ".join(f"ch {c}={pulses[c]}" for c in arm.channels)
        if off:
            checks.append(Check("servo pulses", None, f"{shown}; off: {', '.join(off)}"))
            arm.home()
            checks.append(Check("home", True, "servos were off: went home (they jump once)"))
        else:
            checks.append(Check("servo pulses", True, shown))
        q0 = arm.joints()
        q1 = q0.copy()
        hi = arm.limits_deg[0, 1]
        q1[0] += 3.0 if q0[0] + 3.0 <= hi else -3.0
        arm.move(q1, seconds=1.0)
        want = int(arm.pulses()[0])
        got = arm.read_pulses([arm.channels[0]])[arm.channels[0]]
        arm.move(q0, seconds=1.0)
        back = arm.read_pulses([arm.channels[0]])[arm.channels[0]]
        ok = abs(got - want) <= 10 and abs(back - int(arm.pulses()[0])) <= 10
        detail = (
            f"base {q0[0]:.1f} -> {q1[0]:.1f} -> {q0[0]:.1f} deg: board reported "
            f"{got} us (wanted {want}) and back {back} us"
        )
        if not ok:
            detail += ": the board did not reach the commanded pulse"
        checks.append(Check("small move and back", ok, detail))
    except EmpirobotError as exc:
        checks.append(Check("small move and back", False, str(exc)))
    finally:
        arm.close()
    return checks


def doctor_camera(camera: Any, config: Any) -> list[Check]:
    """Camera checks: a frame, its brightness, and whether the threshold separates parts."""
    import numpy as np

    from empirobot.errors import EmpirobotError
    from empirobot.vision import otsu_threshold, perceive, to_gray

    try:
        frame = camera.capture()
    except EmpirobotError as exc:
        return [Check("camera frame", False, str(exc))]
    finally:
        camera.close()
    h, w = frame.shape[:2]
    checks = [Check("camera frame", True, f"{w} x {h} BGR")]
    gray = to_gray(frame)
    mean = float(gray.mean())
    if mean < 40:
        checks.append(Check("brightness", False, f"mean grey {mean:.0f}: lights off or lens cap?"))
        return checks
    if float(gray.std()) < 3:
        checks.append(Check("contrast", False, f"grey {mean:.0f} everywhere: nothing in view?"))
        return checks
    checks.append(Check("brightness", True, f"mean grey {mean:.0f}"))
    p = config.perception
    t = int(p.threshold)
    otsu = int(otsu_threshold(gray))
    percept = perceive(frame, threshold=t, object_is=p.object_is)
    inside = [b for b in percept.blobs if not b.touches_border]
    border = len(percept.blobs) - len(inside)
    near = float(np.mean(np.abs(gray.astype(int) - t) <= 10)) * 100
    obj = gray < t if p.object_is == "dark" else gray >= t
    dark = float(np.median(gray[obj])) if obj.any() else float("nan")
    light = float(np.median(gray[~obj])) if (~obj).any() else float("nan")
    detail = (
        f"threshold {t} (Otsu {otsu}): {len(inside)} part(s), parts grey {dark:.0f}, "
        f"table grey {light:.0f}, {near:.1f} % of pixels within 10 of the threshold"
    )
    problems = []
    if len(inside) < 2:
        problems.append(f"expected parts A and B, found {len(inside)}")
    if border:
        problems.append(f"{border} region(s) touch the image border (table edge, shadows?)")
    if near > 5:
        problems.append("many pixels sit near the threshold: more light or contrast")
    if len(inside) < 2 and otsu != t:
        alt = perceive(frame, threshold=otsu, object_is=p.object_is)
        n_alt = sum(not b.touches_border for b in alt.blobs)
        if n_alt >= 2:
            problems.append(
                f"threshold {otsu} (Otsu) finds {n_alt}: set threshold = {otsu} in the "
                "perception section of cell.toml"
            )
    checks.append(
        Check("threshold separates the parts", not problems, "; ".join([detail, *problems]))
    )
    return checks


def doctor_data(folder: Any, *, salvage: bool = False, confirm: Any = None) -> list[Check]:
    """Data folder checks (empirobot.store.check_data_folder): the experience database and
    the models. With `salvage` and a failed check, `confirm(question) -> bool` is asked
    before what is intact of the database is copied (empirobot.store.salvage_database) into
    a new file beside it; the damaged file is never changed."""
    from pathlib import Path

    from empirobot.store import check_data_folder, salvage_database

    folder = Path(folder)
    result = check_data_folder(folder)
    detail = "\n      ".join([str(folder), *result.lines])
    checks = [Check("data folder", bool(result.ok), detail)]
    if result.ok or not salvage:
        return checks
    src = folder / "experience.sqlite3"
    dst = _free_name(folder / "experience-salvaged.sqlite3")
    if confirm is not None and not confirm(f"copy what is intact of {src} to {dst}?"):
        checks.append(Check("salvage", None, "not salvaged (you said no); nothing changed"))
        return checks
    done = salvage_database(src, dst)
    checks.append(Check("salvage", True, _salvage_detail(done, dst)))
    return checks


def _free_name(path: Any) -> Any:
    """`path`, or path-1, path-2 ... (before the suffix) when it exists: never overwrite."""
    i = 1
    out = path
    while out.exists():
        out = path.with_name(f"{path.stem}-{i}{path.suffix}")
        i += 1
    return out


def _salvage_detail(result: Any, dst: Any) -> str:
    text = "\n      ".join(result.lines)
    return f"{dst}\n      {text}\n      (move it to experience.sqlite3 to use it)"


def doctor(
    arm: Any, camera: Any, config: Any, data: Any, *, salvage: bool = False, confirm: Any = None
) -> list[Check]:
    """The checks asked for: the board of `arm`, the frames of `camera`, the data folder
    `data` (each skipped when None; see doctor_board, doctor_camera, doctor_data)."""
    checks: list[Check] = []
    if arm is not None:
        checks += doctor_board(arm)
    if camera is not None:
        checks += doctor_camera(camera, config)
    if data is not None:
        checks += doctor_data(data, salvage=salvage, confirm=confirm)
    return checks


MARKS = {True: "[green]ok  [/]", False: "[red]FAIL[/]", None: "[yellow]note[/]"}


def report_lines(checks: list[Check]) -> list[str]:
    """One line (rich markup, the texts escaped) per check, ok / FAIL / note, then the
    verdict: how many failed, or "all checks passed"."""
    from rich.markup import escape

    lines = [f"{MARKS[c.ok]} {escape(c.name)}: {escape(c.detail)}" for c in checks]
    failed = sum(c.ok is False for c in checks)
    return [*lines, f"{failed} check(s) failed" if failed else "all checks passed"]


def ask_from(
    stream: TextIO, prompt: Callable[[str], None], *, yes: bool = False
) -> Callable[[str], bool]:
    """A `confirm(question) -> bool` for doctor_data: `prompt` shows the question and
    " [y/N] ", a line read from `stream` answers it (y or yes; the end of input is no);
    with `yes`, True without asking."""

    def confirm(question: str) -> bool:
        if yes:
            return True
        prompt(f"{question} [y/N] ")
        return stream.readline().strip().lower() in ("y", "yes")

    return confirm
