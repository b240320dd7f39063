"""One way to teach and to run: taught examples, scene sources, `teach` and `run_episodes`.

Every command that teaches or runs the robot (`demo`, `learn`, `run`, `sim teach`) goes
through here:

- `TaughtExample`: one taught scene, what the camera saw (A's centroid and angle, B's
  centroid, pixels and degrees in the image frame) and the joints the teacher showed
  (degrees, commanded), with where the gripper's marker was seen at the grasp and at the
  placement (pixels, NaN when not seen) and whether the robot's camera test passed.
- One CSV format for taught examples (`TAUGHT_COLUMNS`), written by `sim teach` and by
  `empirobot teach` on a real arm, read by `learn --taught-csv`, `bpnet train` (any
  columns by name) and this module. `TaughtExample` and the CSV live in empirobot.taught
  (below the hardware, which writes it too) and are re-exported here.
- A `SceneSource` lays out scene i: `SimScenes` (the simulated cell on a named seed stream,
  so taught, unseen and autonomous scenes never coincide) or `PersonScenes` (a person lays
  the parts out and presses Enter).
- `teach(robot, teacher, scenes, n)` and `run_episodes(robot, scenes, n, ...)`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from empirobot.errors import EmpirobotError
from empirobot.taught import (  # noqa: F401 (re-exported: the one taught-pose format)
    MAX_VALUE,
    TAUGHT_COLUMNS,
    TaughtExample,
    append_taught_csv,
    read_taught_csv,
    taught_csv_text,
    taught_rows,
    write_taught_csv,
)

# scene-seed streams of the simulated cell
TAUGHT, UNSEEN, AUTONOMOUS, UNKNOWN, LEARN = 1, 2, 3, 4, 5
STREAMS = {"taught": TAUGHT, "unseen": UNSEEN, "autonomous": AUTONOMOUS, "unknown": UNKNOWN,
           "learn": LEARN}  # fmt: skip


def scene_seed(seed: int, stream: int, i: int) -> int:
    """A scene's seed from the run's seed, the stream and the index."""
    return int(np.random.SeedSequence([seed, stream, i]).generate_state(1)[0])


# --------------------------------------------------------------------------- scenes


class NoMoreScenes(EmpirobotError):
    """The scene source has no more scenes (e.g. the person at the arm chose to stop)."""


class SceneSource(Protocol):
    """Lays out scene ``i`` in front of the robot and returns its name."""

    def scene(self, i: int) -> str: ...


@dataclass
class SimScenes:
    """Scenes of a simulated cell (anything with ``reset(seed)``) on one seed stream."""

    cell: Any
    seed: int
    stream: int = TAUGHT
    seeds: list[int] | None = None  # explicit scene seeds (e.g. a teacher's chosen spread)

    def seed_of(self, i: int) -> int:
        if self.seeds is not None:
            return int(self.seeds[i])
        return scene_seed(self.seed, self.stream, i)

    def scene(self, i: int) -> str:
        """Lay out scene i; its name "sim:<cell seed>:<scene seed>" says how to lay it out
        again (the cell seed fixes the cell's hidden truth)."""
        sd = self.seed_of(i)
        self.cell.reset(sd)
        return f"sim:{getattr(self.cell, 'seed', self.seed)}:{sd}"


@dataclass
class PersonScenes:
    """A person lays out the parts: ``ask(message)`` waits for them and returns False when
    they choose to stop (then `NoMoreScenes`). ``label(i)`` names scene i in the message."""

    ask: Callable[[str], bool]
    label: Callable[[int], str] = lambda i: f"scene {i + 1}"
    what: str = "lay parts A and B apart in view, then Enter (q: stop)"

    def scene(self, i: int) -> str:
        if not self.ask(f"{self.label(i)}: {self.what}"):
            raise NoMoreScenes(f"stopped before {self.label(i)}")
        return f"person:{i + 1}"


class ReplayTeacher:
    """A Teacher that shows the joints of taught examples again, one example per scene in
    order (the scene names "sim:<cell seed>:<scene seed>" say on which simulated cell and
    scene each was taught)."""

    def __init__(self, examples: list[TaughtExample]) -> None:
        if not examples:
            raise EmpirobotError("no taught examples to replay")
        self.examples = list(examples)
        self._i = -1

    def _parsed(self) -> list[tuple[int, int]]:
        out = []
        for e in self.examples:
            parts = e.scene.split(":")
            if parts[0] == "arm":
                raise EmpirobotError(
                    f"taught scene {e.scene!r} was taught on a real arm (empirobot teach): its "
                    "table cannot be laid out again in the simulator; train nets on the CSV "
                    "with `empirobot bpnet train`, or teach the arm with `empirobot run "
                    "--teacher`"
                )
            if len(parts) != 3 or parts[0] != "sim" or not all(p.isdigit() for p in parts[1:]):
                raise EmpirobotError(
                    f"taught scene {e.scene!r} is not a simulated scene"
                    " ('sim:<cell seed>:<scene seed>'): it cannot be laid out again"
                )
            out.append((int(parts[1]), int(parts[2])))
        return out

    def cell_seed(self) -> int:
        """The seed of the simulated cell the examples were taught on (one for all)."""
        seeds = {c for c, _ in self._parsed()}
        if len(seeds) != 1:
            raise EmpirobotError(f"the taught examples come from {len(seeds)} different cells")
        return seeds.pop()

    def scene_seeds(self) -> list[int]:
        """The simulated scene seed of each example (EmpirobotError for other scenes)."""
        return [s for _, s in self._parsed()]

    def grasp_joints(self, part: Any = "A") -> np.ndarray:
        """The next example's grasp joints (4,), degrees."""
        self._i += 1
        if self._i >= len(self.examples):
            raise EmpirobotError(f"only {len(self.examples)} taught examples to replay")
        return np.asarray(self.examples[self._i].grasp_q, dtype=float)

    def place_joints(self, part: Any = "B") -> np.ndarray:
        """The current example's place joints (4,), degrees."""
        return np.asarray(self.examples[max(self._i, 0)].place_q, dtype=float)


def spread_scenes(cell: Any, seed: int, n: int, candidates: int = 400) -> list[int]:
    """The seeds of ``n`` scenes a careful teacher would choose on a simulated cell: spread
    over the work space (greedy farthest-point selection among ``candidates`` random scenes
    of the taught stream, on A's position and angle and B's position, each scaled by its
    spread). Reads the cell's truth: this is the teacher choosing, not the robot."""
    seeds = [scene_seed(seed, TAUGHT, i) for i in range(candidates)]
    feats = []
    for sd in seeds:
        cell.reset(sd)
        a, b = cell.truth.poses["A"], cell.truth.poses["B"]
        h = np.deg2rad(a.yaw_deg)
        feats.append([a.x, a.y, 30 * np.cos(h), 30 * np.sin(h), b.x, b.y])
    F = np.array(feats)
    F = (F - F.mean(axis=0)) / np.maximum(F.std(axis=0), 1e-9)
    chosen = [int(np.argmin(np.linalg.norm(F, axis=1)))]  # start near the middle
    d = np.linalg.norm(F - F[chosen[0]], axis=1)
    while len(chosen) < n:
        k = int(np.argmax(d))
        chosen.append(k)
        d = np.minimum(d, np.linalg.norm(F - F[k], axis=1))
    return [seeds[k] for k in chosen]


# --------------------------------------------------------------------------- teach / run


def teach(
    robot: Any,
    teacher: Any,
    scenes: SceneSource,
    n: int,
    *,
    progress: Callable[[str, int, int], None] | None = None,
    train: bool = True,
) -> list[TaughtExample]:
    """Teach ``n`` scenes, then (``train``) train the robot. With an experience store the
    whole teaching is one transaction (`ExperienceStore.batch`): a run killed while
    teaching leaves nothing of it, and the next run teaches again from the start, so
    nothing is ever doubled. Returns the new taught examples."""
    if n < 1:
        raise EmpirobotError(f"teach at least one scene, got {n}")
    store = getattr(robot, "store", None)
    batch = store.batch() if store is not None else _Null()
    with batch:
        start = len(robot.taught)
        for i in range(n):
            name = scenes.scene(i)
            robot.teach(teacher, scene=name)
            if progress is not None:
                progress("teach", i + 1, n)
        if train:
            robot.train()
    return robot.taught[start:]


def run_episodes(
    robot: Any,
    scenes: SceneSource,
    n: int,
    *,
    start: int = 0,
    teacher: Any = None,
    on_episode: Callable[[int, Any], None] | None = None,
) -> Iterator[Any]:
    """Run ``n`` episodes on scenes ``start .. start + n - 1``; yields each EpisodeResult
    (``on_episode(i, result)`` is called first). Ends early when the scenes do
    (`NoMoreScenes`)."""
    for i in range(start, start + n):
        try:
            scenes.scene(i)
        except NoMoreScenes:
            return
        result = robot.episode(teacher)
        if on_episode is not None:
            on_episode(i, result)
        yield result


class _Null:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None
