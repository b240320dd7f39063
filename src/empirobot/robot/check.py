"""`check_arm(arm)`: one conformance test run against every Arm implementation.

Like gymnasium's `check_env`: it drives the arm through the Arm protocol
(`empirobot.robot.interfaces.Arm`) and raises `ArmCheckError` naming the first broken rule.
It moves the arm only near its home pose, so it is safe on a real arm with a clear table.

Rules checked, in order:
1. `limits_deg` is a (4, 2) array of finite numbers with lower < upper.
2. after `home()`, `joints()` is a finite (4,) array within the limits.
3. `move(q)` to home with the base turned 5 degrees toward the middle of its range:
   `joints()` then returns q (within 0.1 degree).
4. a target beyond a limit, a wrong shape and a non-finite value are refused (raise), and
   `joints()` is unchanged afterwards.
5. `grip(True)` and `grip(False)` work.
6. `home()` returns to the home joints.
7. the arm is a context manager (`with arm as a`, `a is arm`); leaving it closes the arm;
   `close()` can be called again; `move` after `close` raises.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError


class ArmCheckError(EmpirobotError):
    """An Arm implementation that breaks the Arm protocol's rules."""


def _fail(msg: str) -> None:
    raise ArmCheckError(f"check_arm: {msg}")


def _refused(arm: Any, q: Any, what: str, before: np.ndarray) -> None:
    try:
        arm.move(q)
    except (EmpirobotError, ValueError, TypeError):
        pass
    else:
        _fail(f"move() accepted {what}: {q!r}")
    after = np.asarray(arm.joints(), dtype=float)
    if not np.allclose(after, before, atol=1e-9):
        _fail(f"a refused move ({what}) changed joints() from {before} to {after}")


def check_arm(arm: Any, *, step_deg: float = 5.0, atol_deg: float = 0.1) -> None:
    """Run the Arm conformance rules (module docstring) on `arm`; raises ArmCheckError.

    The arm is closed at the end (rule 7).
    """
    limits = np.asarray(getattr(arm, "limits_deg", None), dtype=float)
    if limits.shape != (4, 2) or not np.all(np.isfinite(limits)):
        _fail(f"limits_deg must be a finite (4, 2) array, got shape {limits.shape}")
    if not np.all(limits[:, 0] < limits[:, 1]):
        _fail(f"limits_deg must have lower < upper, got {limits.tolist()}")
    if not (hasattr(arm, "__enter__") and hasattr(arm, "__exit__")):
        _fail("the arm must be a context manager (__enter__/__exit__)")

    with arm as entered:
        if entered is not arm:
            _fail("__enter__ must return the arm itself")
        arm.home()
        q_home = np.asarray(arm.joints(), dtype=float)
        if q_home.shape != (4,) or not np.all(np.isfinite(q_home)):
            _fail(f"joints() must be a finite (4,) array, got {q_home!r}")
        if np.any(q_home < limits[:, 0] - 1e-9) or np.any(q_home > limits[:, 1] + 1e-9):
            _fail(f"home joints {q_home} lie outside the limits")

        target = q_home.copy()
        middle = limits[0].mean()
        target[0] += step_deg if target[0] < middle else -step_deg
        arm.move(target, seconds=0.0)
        got = np.asarray(arm.joints(), dtype=float)
        if not np.allclose(got, target, atol=atol_deg):
            _fail(f"after move({target.tolist()}) joints() returned {got.tolist()}")

        before = got
        beyond = target.copy()
        beyond[0] = limits[0, 1] + 5.0
        _refused(arm, beyond, "a target beyond the base's upper limit", before)
        beyond = target.copy()
        beyond[1] = limits[1, 0] - 5.0
        _refused(arm, beyond, "a target below the shoulder's lower limit", before)
        _refused(arm, np.zeros(3), "a joint vector of shape (3,)", before)
        bad = target.copy()
        bad[2] = np.nan
        _refused(arm, bad, "a NaN joint angle", before)

        arm.grip(True)
        arm.grip(False)
        arm.home()
        back = np.asarray(arm.joints(), dtype=float)
        if not np.allclose(back, q_home, atol=atol_deg):
            _fail(f"home() gave {back.tolist()}, the first home() gave {q_home.tolist()}")

    try:
        arm.close()
    except Exception as exc:  # close() must be idempotent
        _fail(f"close() after the context manager closed the arm raised {exc!r}")
    try:
        arm.move(q_home)
    except (EmpirobotError, ValueError, RuntimeError):
        pass
    else:
        _fail("move() after close() did not raise")
