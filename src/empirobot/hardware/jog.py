"""The jog screen: a person moves the arm with keys and sees the parts.

`TeachState` is what the screen shows; `teach_keys` applies one jog key to it (moving the
arm within its limits); `teach_screen` draws it (rich); `key_loop` feeds keys to a step
and redraws the screen (live on a terminal, printed after each scripted line otherwise).
`JogTeacher` is that person as the learning robot's Teacher (empirobot.robot.interfaces)
for `run --teacher` on a real arm; `empirobot teach` is empirobot.hardware.teach_session.

Keys: 1-4 choose the joint (or < >), + - step it, f / v / c fine (1 deg), very fine
(0.2 deg) or coarse (5 deg) steps, g the gripper, h home (and look), q quit.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from empirobot.robot.keys import LINE_END
from empirobot.robot.safety import is_machine_fault, stopping

TEACH_KEYS = (
    "1-4 joint  +/- step  f/v/c fine/very fine/coarse  g gripper\n"
    "a record grasp of A  b record place on B  h home + look  q quit"
)
JOG_KEYS = (
    "1-4 joint  +/- step  f/v/c fine/very fine/coarse  g gripper\n"
    "Enter (or {confirm}) this is the pose  h home  q quit"
)


def arm_pulses(arm: Any) -> list[int] | None:
    pulses = getattr(arm, "pulses", None)
    if not callable(pulses):
        return None
    try:
        return [int(p) for p in pulses()]
    except Exception:
        return None


def parts_of(percept: Any) -> dict[str, Any]:
    """B = the largest blob not touching the border, A = the second (the learning robot's
    teaching convention); the rest are listed as '?'."""
    blobs = [b for b in percept.blobs if not b.touches_border]
    named: dict[str, Any] = {}
    if blobs:
        named["B"] = blobs[0]
    if len(blobs) > 1:
        named["A"] = blobs[1]
    for i, b in enumerate(blobs[2:]):
        named[f"?{i + 1}"] = b
    return named


# --------------------------------------------------------------------------- teach


STEPS_DEG: dict[str, float] = {"coarse": 5.0, "fine": 1.0, "very fine": 0.2}
STEP_KEYS: dict[str, str] = {"c": "coarse", "f": "fine", "v": "very fine"}


@dataclass
class TeachState:
    """What the teach screen shows and the keys change."""

    q: Any  # (4,) degrees, commanded
    limits: Any  # (4, 2)
    joint: int = 0
    step: str = "coarse"  # a key of STEPS_DEG
    gripper_closed: bool = False
    look: int = 0
    threshold: int = 128
    parts: dict[str, Any] = field(default_factory=dict)
    taught: int = 0  # examples written this session
    grasp: Any = None  # this look's grasp of A (a teach_session.Shown), until b: the place
    scene_taught: bool = False  # this look's scene is written: lay out a new one, then h
    message: str = ""

    @property
    def step_deg(self) -> float:
        return STEPS_DEG[self.step]


def teach_screen(
    state: TeachState,
    arm: Any,
    title: str,
    out: Path | None = None,
    camera: str | None = None,
    keys: str = TEACH_KEYS,
) -> Any:
    """The teach screen; without `out` (the JogTeacher) no parts and no records."""
    from rich.console import Group
    from rich.panel import Panel
    from rich.table import Table

    from empirobot.config import JOINTS

    pulses = arm_pulses(arm)
    joints = Table(box=None, pad_edge=False, header_style="bold")
    for col, just in (("", "left"), ("joint", "left"), ("angle", "right"), ("pulse", "right")):
        joints.add_column(col, justify=just)
    joints.add_column("limits", justify="right")
    for i, name in enumerate(JOINTS):
        mark = ">" if i == state.joint else " "
        pulse = f"{pulses[i]} us" if pulses else "-"
        lo, hi = state.limits[i]
        style = "bold reverse" if i == state.joint else ""
        joints.add_row(
            mark,
            f"{i + 1} {name}",
            f"{state.q[i]:7.1f} deg",
            pulse,
            f"[{lo:g}, {hi:g}]",
            style=style,
        )
    step = f"{state.step} {state.step_deg:g} deg"
    grip = "closed" if state.gripper_closed else "open"
    status = f"gripper {grip}    step {step}" + (f"    camera {camera}" if camera else "")
    parts = Table(box=None, pad_edge=False, header_style="bold")
    for col in ("part", "Kx px", "Ky px", "theta deg", "heading deg", "area px"):
        parts.add_column(col, justify="right" if col != "part" else "left")
    for name, b in state.parts.items():
        parts.add_row(
            name,
            f"{b.kx:.1f}",
            f"{b.ky:.1f}",
            f"{b.theta_deg:.1f}",
            f"{b.heading_deg:.1f}",
            f"{b.area:.0f}",
        )
    if state.scene_taught:
        now = "this scene is taught: lay out a new one, then h"
    elif state.grasp is not None:
        now = f"grasp of A at {_deg(state.grasp.q)} deg: now the place on B (b)"
    else:
        now = "show the grasp of A (a), then the place on B (b)"
    seen = (
        f"parts seen at home (look {state.look}, threshold {state.threshold})"
        if state.parts
        else f"no parts seen (look {state.look}, threshold {state.threshold})"
    )
    lines: list[Any] = [joints, "", status, ""]
    if out is not None:
        lines += [
            seen,
            parts,
            "",
            f"taught {state.taught} example(s) -> {out}",
            f"now: {now}",
        ]
    lines += [f"last: {state.message}", "", "keys: " + keys.replace("\n", "\n      ")]
    body = Group(*lines)
    return Panel(body, title=title, expand=False)


def _deg(q: Any) -> list[float]:
    import numpy as np

    return np.round(np.asarray(q, dtype=float), 1).tolist()


def teach_keys(state: TeachState, key: str, arm: Any) -> bool:
    """Apply one jog key (joint, step, size, gripper, q) to `state`, moving `arm`; returns
    False on quit. A refused move is said on the `last:` line (state.message)."""
    import numpy as np

    from empirobot.config import JOINTS

    with refusals(state, arm):
        if key in "1234" and key:
            state.joint = int(key) - 1
            state.message = f"joint {key} ({JOINTS[state.joint]})"
        elif key in (">", "<"):
            state.joint = (state.joint + (1 if key == ">" else -1)) % len(JOINTS)
            state.message = f"joint {state.joint + 1} ({JOINTS[state.joint]})"
        elif key in ("+", "=", "-", "_"):
            sign = 1.0 if key in ("+", "=") else -1.0
            q = np.asarray(state.q, dtype=float).copy()
            j = state.joint
            q[j] += sign * state.step_deg
            lo, hi = state.limits[j]
            if not lo <= q[j] <= hi:
                state.message = f"{JOINTS[j]} would leave its limits [{lo:g}, {hi:g}]: not moved"
            else:
                arm.move(q, seconds=0.3)
                state.q = arm.joints()
                state.message = f"{JOINTS[j]} -> {state.q[j]:.1f} deg"
        elif key in STEP_KEYS:
            state.step = STEP_KEYS[key]
            state.message = f"{state.step} steps ({state.step_deg:g} deg)"
        elif key == "g":
            arm.grip(not state.gripper_closed)
            state.gripper_closed = not state.gripper_closed
            state.message = "gripper " + ("closed" if state.gripper_closed else "opened")
        elif key in ("q", "\x04"):
            return False
        elif key in ("\n", " "):
            pass
        else:
            state.message = f"unknown key {key!r}"
    return True


@contextlib.contextmanager
def refusals(state: TeachState, arm: Any) -> Iterator[None]:
    """A move or a look the arm or the camera refuses (an EmpirobotError, a ValueError)
    goes on the `last:` line and the session goes on; a machine fault ends it."""
    from empirobot.errors import EmpirobotError

    try:
        yield
    except (EmpirobotError, ValueError) as exc:
        if is_machine_fault(exc):
            raise
        state.message = f"refused: {exc}"
        state.q = arm.joints()


class TeachingAbandoned(Exception):
    """The person pressed q while asked to show a pose (not an error of the user's files)."""


class JogTeacher:
    """A person at the keyboard as the Teacher (empirobot.robot.interfaces): asked for the
    joints that grasp A (or place it on B), they jog the arm with the teach keys and confirm
    with Enter (or a / b); q raises TeachingAbandoned. For `run --teacher` on a real arm.

    arm: the Arm; keys: an iterator of keys (see `key_reader`); con: a rich console;
    live: redraw one screen in place (a terminal) instead of printing it after each line.
    """

    def __init__(self, arm: Any, keys: Iterator[str], con: Any, *, live: bool = False) -> None:
        self.arm = arm
        self.keys = keys
        self.con = con
        self.live = live

    def grasp_joints(self, part: Any) -> Any:
        """Joints (4,), degrees, the person showed for grasping `part` (A)."""
        return self._show(f"show the grasp of {part}", "a")

    def place_joints(self, part: Any) -> Any:
        """Joints (4,), degrees, the person showed for placing A on `part` (B)."""
        return self._show(f"show the place on {part}", "b")

    def _show(self, what: str, confirm: str) -> Any:
        import numpy as np

        arm = self.arm
        state = TeachState(q=np.asarray(arm.joints()), limits=np.asarray(arm.limits_deg))
        state.gripper_closed = bool(getattr(arm, "gripper_closed", False))
        state.message = f"{what}: jog the arm there, then press Enter (or {confirm}); q quits"
        title = f"teacher: {what}"

        def screen() -> Any:
            return teach_screen(state, arm, title, keys=JOG_KEYS.format(confirm=confirm))

        def step(key: str) -> bool:  # False: confirmed
            if key in ("\n", confirm):
                return False
            if key == "q":
                raise TeachingAbandoned(f"the teacher quit while asked to {what}")
            if key == "h":
                arm.home()
                state.q = arm.joints()
                state.message = "home"
            elif key in ("a", "b"):
                state.message = f"press {confirm} or Enter to confirm ({what})"
            else:
                teach_keys(state, key, arm)
            return True

        with stopping(arm):
            key_loop(self.keys, step, screen, self.con, live=self.live)
        return np.asarray(arm.joints(), dtype=float)


def key_loop(
    keys: Iterable[str],
    step: Callable[[str], bool],
    screen: Callable[[], Any],
    con: Any,
    *,
    live: bool,
    redraw: tuple[str, ...] = (LINE_END,),
) -> None:
    """Feed `keys` to `step` until it returns False (or the keys end), showing `screen()`
    on the rich console `con`: with `live` (a terminal) one screen redrawn in place after
    each key; otherwise printed once, then again at each of the `redraw` keys (the end of
    a scripted line), which are not passed to `step`."""
    if live:
        from rich.live import Live

        with Live(screen(), console=con, auto_refresh=False) as view:
            for key in keys:
                if not step(key):
                    break
                view.update(screen(), refresh=True)
        return
    con.print(screen())
    for key in keys:
        if key in redraw:
            con.print(screen())
        elif not step(key):
            break
