"""`empirobot teach`: a person at the arm shows taught examples, one scene each, appended to
the one taught-pose CSV (empirobot.taught, the format `sim teach` writes and `bpnet train`
and `learn --taught-csv` read).

A taught example is what `LearningRobot.teach` records, measured the same way:

- the look: the arm at home (out of view), one frame perceived with the cell's threshold
  (rotation-normalised patterns, as the robot perceives); B = the largest part not
  touching the border, A = the second (the robot's teaching convention); net A's inputs
  (Kx, Ky, heading; `features_a`, eq. 1-6) and net B's (Kx, Ky; `features_b`), pixels and
  degrees, and A's area, pixels;
- the grasp (key a) and the place (key b, A in the gripper) the person jogged to, in that
  order and in the same look: the commanded joints, degrees, and where the camera sees
  the gripper's red marker in a frame taken at that pose (`find_marker`, pixels; empty
  when it is not in view, as the robot records NaN);
- `assembled`: always 1. The robot's camera test of an assembly (learning.scene.placed_in)
  needs image targets fitted from three taught marker positions and its own learned grasp
  point, which a person's first examples do not have; the robot takes its first taught
  examples as assembled too, and a person who saw the place fail does not press b.

The example is written when b is pressed (the file is rewritten atomically, its rows
kept); h goes home and looks again, after the person laid out a new scene. A table in
front of a real arm cannot be laid out again in the simulator, so the scene names are
"arm:<arm kind>:<UTC time of the session>:<look>", which `learn --taught-csv` refuses
with a message (it replays "sim:<cell seed>:<scene seed>" scenes).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.hardware.jog import (
    TEACH_KEYS,
    TeachState,
    key_loop,
    parts_of,
    refusals,
    teach_keys,
    teach_screen,
)
from empirobot.robot.keys import LINE_END


@dataclass(frozen=True)
class Shown:
    """A pose the person showed: joints (4,) deg, commanded, and the marker's pixel (u, v)
    seen there (NaN when not seen)."""

    q: np.ndarray
    marker_px: np.ndarray


def look(state: TeachState, arm: Any, camera: Any, config: Any) -> None:
    """Home, one frame, the parts (A, B and the rest) as the learning robot perceives them;
    a grasp shown in the previous look is dropped."""
    from empirobot.vision import perceive

    arm.home()
    state.q = arm.joints()
    state.gripper_closed = False
    p = config.perception
    percept = perceive(
        camera.capture(), threshold=p.threshold, object_is=p.object_is, normalize_rotation=True
    )
    state.threshold = int(percept.threshold)
    state.parts = parts_of(percept)
    state.look += 1
    dropped = " (the grasp of A shown before was dropped)" if state.grasp is not None else ""
    state.grasp, state.scene_taught = None, False
    names = ", ".join(state.parts) or "nothing"
    state.message = f"home; look {state.look}: saw {names}{dropped}"


def shown(arm: Any, camera: Any) -> Shown:
    """The arm's joints and the marker in a frame taken at this pose."""
    from empirobot.vision.marker import find_marker

    m = find_marker(camera.capture())
    marker = np.full(2, np.nan) if m is None else np.asarray(m, dtype=float)
    return Shown(np.asarray(arm.joints(), dtype=float), marker)


def example(state: TeachState, scene: str, grasp: Shown, place: Shown) -> Any:
    """The TaughtExample of this look's A and B and the two poses shown."""
    from empirobot.control.neurovision import features_a, features_b
    from empirobot.taught import TaughtExample

    a, b = state.parts["A"], state.parts["B"]
    xa, xb = features_a(a), features_b(b)
    return TaughtExample(
        scene=scene,
        a_kx=float(xa[0]),
        a_ky=float(xa[1]),
        a_angle_deg=float(xa[2]),
        b_kx=float(xb[0]),
        b_ky=float(xb[1]),
        grasp_q=grasp.q,
        place_q=place.q,
        marker_grasp_px=grasp.marker_px,
        marker_place_px=place.marker_px,
        a_area=float(a.area),
        pattern_a=a.pattern,
        pattern_b=b.pattern,
    )


def _seen(s: Shown) -> str:
    if not np.all(np.isfinite(s.marker_px)):
        return "marker not seen (on the gripper and in view?)"
    return f"marker at ({s.marker_px[0]:.1f}, {s.marker_px[1]:.1f}) px"


def record(state: TeachState, key: str, arm: Any, camera: Any, out: Path, scene: str) -> None:
    """Key a (the grasp of A) or b (the place on B, which writes the example to `out`)."""
    from empirobot.taught import append_taught_csv

    q = np.round(np.asarray(arm.joints(), dtype=float), 1).tolist()
    if "A" not in state.parts:
        seen = ", ".join(state.parts) or "nothing"
        state.message = f"look {state.look} saw {seen}, not A and B: lay them out, then h"
    elif state.scene_taught:
        state.message = f"the scene of look {state.look} is taught: lay out a new one, then h"
    elif key == "a":
        again = " again" if state.grasp is not None else ""
        state.grasp = shown(arm, camera)
        state.message = f"recorded the grasp of A{again} at {q} deg, {_seen(state.grasp)}"
    elif state.grasp is None:
        state.message = "show the grasp of A first (a), then the place on B (b)"
    else:
        place = shown(arm, camera)
        append_taught_csv(out, [example(state, scene, state.grasp, place)])
        state.taught += 1
        state.grasp, state.scene_taught = None, True
        state.message = f"recorded the place on B at {q} deg, {_seen(place)}: example -> {out}"


def teach_session(
    arm: Any,
    camera: Any,
    config: Any,
    keys: Iterable[str],
    con: Any,
    out: Path,
    arm_kind: str,
    port: str | None = None,
    camera_label: str | None = None,
    live: bool = False,
) -> int:
    """`empirobot teach` with a made arm ("sim" or "ssc32" on `port`) and camera (named
    `camera_label` on the screen): check `out` (`check_appendable`), open the arm, look,
    and apply the person's keys until q, then home; returns the number of examples
    appended to `out`. `con`: a rich console; the screen is redrawn in place when `live`
    (a terminal), else printed after each line of keys."""
    from empirobot.taught import check_appendable

    check_appendable(out)
    opener = getattr(arm, "open", None)
    if callable(opener):
        opener()
    version = getattr(arm, "version_", None)
    where = f" on {port}" if arm_kind == "ssc32" and port else ""
    title = f"teach: arm {arm_kind}{where}" + (f" ({version})" if version else "")
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    state = TeachState(q=np.asarray(arm.joints()), limits=np.asarray(arm.limits_deg))
    look(state, arm, camera, config)

    def step(key: str) -> bool:
        if key not in ("h", "a", "b"):
            return teach_keys(state, key, arm)
        with refusals(state, arm):
            if key == "h":
                look(state, arm, camera, config)
            else:
                record(state, key, arm, camera, out, f"arm:{arm_kind}:{stamp}:{state.look}")
        return True

    def screen() -> Any:
        return teach_screen(state, arm, title, out, camera_label, keys=TEACH_KEYS)

    key_loop(keys, step, screen, con, live=live, redraw=(LINE_END, "\n"))
    arm.home()
    return state.taught
