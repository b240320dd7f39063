"""The learning robot on the terminal (rich): the demo's tables in 80 columns, a progress
display that is a bar on a terminal and plain lines in a log, and one line per episode.

The commands only print what these return; the numbers come typed from
`empirobot.learning.results` (the demo) and `empirobot.learning.robot` (an episode).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from empirobot.errors import EmpirobotError
from empirobot.learning.results import ExperimentResults
from empirobot.report.robot_report import (
    comparison_table,
    joints,
    signed,
    table3_rows,
    target_rows,
)

#: What the demo's progress steps are, in words (the experiment names them by key).
STEP_WORDS = {
    "teach": "teaching the poses",
    "train": "training the nets",
    "unseen_before": "unseen scenes, taught",
    "unseen_after": "unseen scenes, learned",
    "autonomous": "autonomous episodes",
    "closed loop": "closed-loop scenes",
}

T = TypeVar("T")
Tick = Callable[..., None]  # tick(what, i, n, info="")


class PlainProgress:
    """Progress for a log or a pipe (stderr not a terminal): a plain line when a task
    starts, at each quarter of it and when it ends, never a bar cut to the width."""

    def __init__(self, con: Console) -> None:
        self.con = con
        self.shown: dict[str, int] = {}

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def tick(self, what: str, i: int, n: int, info: str = "") -> None:
        step = i * 4 // max(n, 1)  # a line at each quarter
        if step <= self.shown.get(what, -1):
            return
        self.shown[what] = step
        line = f"{STEP_WORDS.get(what, what)}: {i}/{n}" + (f"  {info}" if info else "")
        self.con.print(line, soft_wrap=True)


def progress_display(con: Console) -> tuple[Any, Tick]:
    """(a context manager, tick(what, i, n, info="")): one bar per step on a terminal,
    `PlainProgress` lines otherwise."""
    if not con.is_terminal:
        plain = PlainProgress(con)
        return plain, plain.tick
    bar = Progress(
        TextColumn("[bold]{task.description:<22}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        console=con,
    )
    tasks: dict[str, Any] = {}

    def tick(what: str, i: int, n: int, info: str = "") -> None:
        if what not in tasks:
            tasks[what] = bar.add_task(STEP_WORDS.get(what, what), total=n, info="")
        bar.update(tasks[what], completed=i, info=info)

    return bar, tick


@contextmanager
def progress_bar(description: str, total: int) -> Iterator[Callable[..., None]]:
    """One rich progress bar on stderr; yields ``advance(n=1, info="")``."""
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        console=Console(stderr=True, highlight=False),
        transient=False,
    ) as bar:
        task = bar.add_task(description, total=total, info="")

        def advance(n: int = 1, info: str = "") -> None:
            bar.update(task, advance=n, info=info)

        yield advance


def _table(title: str | None = None) -> Table:
    return Table(title=title, box=None, pad_edge=False, header_style="bold underline")


def stats_table(results: ExperimentResults) -> Table:
    """The unseen-scene comparison (`comparison_table`) in 80 columns: long headers on two
    lines."""
    t = comparison_table(results)
    table = _table(t.caption)
    heads = []
    for k, h in enumerate(t.header):
        head, _, tail = h.partition(" ")
        if k > 0 and tail and len(h) > 8 and len(head) > 1:  # "paper nets" on two lines:
            h = f"{head}\n{tail}"  # room for more columns in 80
        heads.append(h)
    two = any("\n" in h for h in heads)
    for k, h in enumerate(heads):
        h = f"\n{h}" if two and "\n" not in h else h  # one-line headers sit on the bottom line
        table.add_column(h, justify="left" if k == 0 else "right", no_wrap=True)
    for row in t.rows:
        table.add_row(*[str(c) for c in row])
    return table


def table3(results: ExperimentResults) -> Table:
    """Table 3, the first three and last two poses (the rows the paper published)."""
    t3 = _table("Table 3: learned poses, joints th1..th4, deg")  # two spaces between
    for h in ("pose", "desired", "final", "err", "paper", "diff"):  # columns: 75 wide
        t3.add_column(h, justify="right", no_wrap=True)
    n = len(results.taught)
    for row in table3_rows(results.taught, results.learned):
        i = row.pose - 1
        if i < 3 or i >= n - 2:
            t3.add_row(
                f"{row.pose} {row.part}" if row.part == "A" else "B",
                joints(row.desired, 1),
                joints(row.final, 1),
                f"{row.err:.3f}",
                "-" if row.paper_err is None else f"{row.paper_err:.1f}",
                signed(row.difference, 1),
            )
        elif i == 3 and row.part == "A":
            t3.add_row("...", "", "", "", "", "")
    return t3


def targets_table(results: ExperimentResults) -> Table:
    """The demo's targets, green where met, red where not."""
    tt = _table("Targets")
    for k, h in enumerate(("what", "target", "empirobot", "paper", "met")):
        tt.add_column(h, no_wrap=k > 0)
    for row in target_rows(results):
        tt.add_row(*row, style="green" if row[-1] == "yes" else "red")
    return tt


def demo_header(config: Any, settings: Any, out: Any) -> str:
    """The demo's first line (rich markup): the cell, its engine, the seed, the teacher and
    the results' folder."""
    who = "the perfect teacher" if settings.oracle_teacher else "a person-like teacher"
    engine = "" if config.sim.engine == "simple" else f" on {config.sim.engine}"
    return (
        f"[bold]empirobot demo[/bold]: the {config.sim.profile} cell{engine}, seed"
        f" {settings.seed}, {who}; results in {out}/"
    )


def demo_results(exp: Any) -> list[Any]:
    """What `empirobot demo` prints after its run, in order: Table 3, Tables 4-5, the
    unseen-scene comparison and the targets, each fitting 80 columns."""
    r: ExperimentResults = exp.results
    out: list[Any] = [
        table3(r),
        "err: max |final - desired|; paper: the paper's on its row of the same number;",
        "diff: empirobot's minus the paper's (report.html has every row)",
        f"\nTables 4-5, poses moved {exp.settings.moved_mm:g} mm, A turned up to"
        f" {exp.settings.moved_deg:g} deg (paper: up to 5 deg):",
    ]
    ms = r.moved_scores
    if ms is not None:
        out.append(
            f"  max joint error {ms.max_err_deg:.3f} deg, mean {ms.mean_err_deg:.3f} deg,"
            f" mean tool error {ms.mean_tool_err_mm:.3f} mm"
        )
    pm = r.paper_nets_moved
    if pm is not None:
        out.append(
            f"  the paper's nets: max joint error {pm.max_err_deg:.3f} deg,"
            f" mean tool error {pm.mean_tool_err_mm:.3f} mm"
        )
    return [*out, stats_table(r), targets_table(r)]


def episode_line(i: int, result: Any) -> str:
    """One line (rich markup) for episode ``i``'s `EpisodeResult`: the verdict, and per
    phase the output chosen, its reliability and the image error before and after."""

    def phase(name: str, ph: Any) -> str:
        if ph is None:
            return f"{name} -"
        fix = f", corrected in {ph.servo_moves} move(s)" if ph.corrected else ""
        return (
            f"{name} {ph.chosen.source} r={ph.chosen.reliability:.2f} "
            f"err {ph.error_before_px:.1f} -> {ph.error_after_px:.1f} px{fix}"
            + ("" if ph.ok else " FAILED")
        )

    verdict = "[green]A on B[/]" if result.success else f"[red]failed[/] ({escape(result.note)})"
    return f"episode {i}: {verdict}; {phase('grasp', result.grasp)}; {phase('place', result.place)}"


class FileErrors:
    """The bad files of a command that goes through many (identify, art1 classify): each
    error is printed on stderr as one line naming its file and the command goes on with the
    others; `finish` then ends it with exit status 1 ("N of M file(s) failed") if any
    failed."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.failed = 0
        self.err = Console(stderr=True, highlight=False)

    def read(self, func: Callable[..., T], *args: Any, **kwargs: Any) -> T | None:
        """``func(*args, **kwargs)``, or None once its EmpirobotError is printed."""
        try:
            return func(*args, **kwargs)
        except EmpirobotError as exc:
            self.failed += 1
            self.err.print(f"[red]error:[/red] {escape(str(exc))}", soft_wrap=True)
            return None

    def each(self, func: Callable[..., T], paths: Iterable[Any], *args: Any) -> Iterator[T]:
        """``func(path, *args)`` for each path in turn, the failed ones left out (`read`)."""
        for path in paths:
            result = self.read(func, path, *args)
            if result is not None:
                yield result

    def finish(self) -> None:
        """Exit 1, after saying how many files failed, if any did."""
        if self.failed:
            self.err.print(f"{self.failed} of {self.total} file(s) failed")
            raise SystemExit(1)
