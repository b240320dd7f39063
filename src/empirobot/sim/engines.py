"""Choosing the cell's engine: `make_cell(config, seed, engine="simple" | "mujoco", **kw)`.

"simple" is `empirobot.sim.cell.SimCell` (tolerance rules, its own renderer, needs
nothing); "mujoco" is `empirobot.sim.mujoco_cell.MujocoCell` (contacts decide, MuJoCo
renders; needs the extra ``mujoco``). Both have the same doors and the same hidden truth
for the same seed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from empirobot.config import ENGINES, CellConfig
from empirobot.errors import EmpirobotError


class UnknownEngine(EmpirobotError):
    """A cell engine name that is neither "simple" nor "mujoco"."""


def check_engine(engine: str) -> str:
    """`engine` itself if it names an engine, else UnknownEngine naming the choices."""
    if engine not in ENGINES:
        raise UnknownEngine(f"unknown cell engine {engine!r}: choose one of {list(ENGINES)}")
    return engine


def make_cell(
    config: CellConfig | None = None, seed: int = 0, *, engine: str = "simple", **kw: Any
) -> Any:
    """A simulated cell of the given engine (`SimCell` or `MujocoCell`); keyword arguments
    (teacher_error_mm, with_c) go to its constructor. MujocoMissing when "mujoco" is asked
    for without the package (the message says `pip install -e '.[mujoco]'`)."""
    if check_engine(engine) == "mujoco":
        from empirobot.sim.mujoco_cell import MujocoCell

        return MujocoCell(config, seed, **kw)
    from empirobot.sim.cell import SimCell

    return SimCell(config, seed, **kw)


POSES: tuple[str, ...] = ("home", "grasp", "place")


def snapshot(
    config: CellConfig | None,
    seed: int,
    *,
    engine: str = "simple",
    pose: str = "home",
    with_c: bool = False,
) -> np.ndarray:
    """One camera frame (BGR) of the scene of ``seed`` with the arm at ``pose``: home, at
    the teacher's grasp of A, or holding A at its place on B (lifted on the way)."""
    if pose not in POSES:
        raise EmpirobotError(f"--pose must be home, grasp or place, got {pose!r}")
    cell = make_cell(config, seed, engine=engine, with_c=with_c)
    if pose in ("grasp", "place"):
        cell.arm.move(cell.teacher.grasp_joints("A"))
    if pose == "place":
        cell.arm.grip(True)
        cell.arm.move(cell.arm.joints() + np.array([0.0, -8.0, -8.0, 16.0]))  # lift A first
        cell.arm.move(cell.teacher.place_joints("B"))
    return cell.camera.capture()
