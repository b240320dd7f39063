"""The simulated cell: scene and parts, camera model and renderer, arm, physics-lite rules,
the teacher (oracle) and a Gymnasium environment.

`from empirobot.sim import SimCell` (imported lazily, so importing `empirobot.sim` is cheap).
"""

from __future__ import annotations

from typing import Any

__all__ = ["SimCell"]


def __getattr__(name: str) -> Any:
    if name == "SimCell":
        from empirobot.sim.cell import SimCell

        return SimCell
    raise AttributeError(f"module 'empirobot.sim' has no attribute {name!r}")
