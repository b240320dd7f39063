"""Uncalibrated visual servoing with Broyden updates, on synthetic cameras."""

import numpy as np
import pytest

from empirobot.control.correction import BroydenServo, MarkerLost


class FakeRig:
    """A camera that sees the actuator through an unknown rotation, scale and a mild
    nonlinearity (like lens distortion)."""

    def __init__(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        a = rng.uniform(-np.pi, np.pi)
        s = rng.uniform(1.5, 3.0)  # pixels per mm
        flip = rng.choice([-1.0, 1.0])
        self.A = (
            s * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) @ np.diag([1, flip])
        )
        self.origin = rng.uniform(100, 400, size=2)
        self.shift = np.zeros(2)
        self.moves = 0

    def move(self, shift: np.ndarray) -> None:
        self.shift = np.asarray(shift, dtype=float)
        self.moves += 1

    def observe(self) -> np.ndarray:
        p = self.A @ self.shift
        return self.origin + p + 1e-4 * np.sum(p**2) * p


@pytest.mark.parametrize("seed", range(8))
def test_converges_onto_target(seed: int) -> None:
    rig = FakeRig(seed)
    servo = BroydenServo(tol_px=0.3)
    target = rig.origin + np.random.default_rng(seed + 100).uniform(-40, 40, size=2)
    res = servo.run(rig.move, rig.observe, target)
    assert res.converged
    assert np.hypot(*(rig.observe() - target)) <= 0.3
    assert res.moves == rig.moves


def test_jacobian_is_kept_between_runs() -> None:
    rig = FakeRig(3)
    servo = BroydenServo(tol_px=0.3)
    first = servo.run(rig.move, rig.observe, rig.origin + np.array([20.0, -10.0]))
    rig.origin = rig.observe()  # the next run starts where this one ended
    rig.shift = np.zeros(2)
    second = servo.run(rig.move, rig.observe, rig.origin + np.array([-15.0, 5.0]))
    assert second.converged and second.moves < first.moves


def test_marker_not_seen() -> None:
    servo = BroydenServo()
    with pytest.raises(MarkerLost):
        servo.run(lambda s: None, lambda: None, np.zeros(2))


def test_refused_moves_are_halved() -> None:
    rig = FakeRig(1)
    limit = 5.0

    def move(shift: np.ndarray) -> None:
        if np.hypot(*shift) > limit:
            raise ValueError("out of reach")
        rig.move(shift)

    servo = BroydenServo(tol_px=0.3, max_moves=40)
    target = rig.origin + rig.A @ np.array([4.0, 0.0])
    res = servo.run(move, rig.observe, target)
    assert res.converged


def test_bad_settings() -> None:
    with pytest.raises(ValueError):
        BroydenServo(gain=0.0)
