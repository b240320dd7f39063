"""The learning robot's report: the demo's tables beside the paper's numbers, and the
pictures (a camera frame, the binary image with blobs and axes, ART-1 templates, the nets'
learning curves, the autonomous learning curve)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from empirobot.datasets import paper_rows
from empirobot.learning.results import ExperimentResults, LearnedRow
from empirobot.report.figures import (
    image_png,
    learning_curve_png,
    loss_curves_png,
    templates_png,
)
from empirobot.report.html import Figure, Section, Table

#: The demo's targets: (`ExperimentResults.value` path, words, comparison, target, the
#: paper's figure).
TARGETS: tuple[tuple[str, str, str, float, str], ...] = (
    ("learned_max_err_deg", "learned poses, max joint error (deg)", "<=", 0.1, "about 1 deg"),
    ("moved_max_err_deg", "moved poses, max joint error (deg)", "<=", 1.0, "up to 5 deg"),
    ("learner_vs_calibrated", "open-loop tool error, learner / calibrated", "<=", 0.8, "-"),
    ("closed_loop.assembly_success", "assembled as the robot runs", ">=", 0.99, "-"),
    ("identification_accuracy", "parts identified", ">=", 1.0, "not measured"),
    ("unknown_rejected", "unknown part rejected", ">=", 1.0, "not measured"),
    ("seconds", "the whole demo (s)", "<=", 90.0, "-"),
)


def target_rows(results: ExperimentResults) -> list[list[str]]:
    """Rows (what, target, empirobot, paper, met?) of the targets table."""
    rows = []
    for key, words, op, target, paper in TARGETS:
        v = results.value(key)
        met = v is not None and (v <= target if op == "<=" else v >= target)
        rows.append(
            [
                words,
                f"{op} {target:g}",
                "-" if v is None else f"{v:.4g}",
                paper,
                "yes" if met else "NO",
            ]
        )
    return rows


def fmt(v: Any, digits: int = 2) -> str:
    """A number for a table cell."""
    if v is None:
        return "-"
    if isinstance(v, float | np.floating):
        return f"{v:.{digits}f}"
    return str(v)


def joints(q: np.ndarray, digits: int = 2) -> str:
    """Four joint angles as one table cell."""
    return " ".join(f"{a:.{digits}f}" for a in np.asarray(q, dtype=float))


@dataclass(frozen=True)
class PoseRow:
    """One part of one taught pose in Table 3, empirobot beside the paper (degrees).

    pose : 1-based pose number; part : "A" (grasp) or "B" (place).
    desired, final : (4,) th1..th4 of empirobot's teacher and trained net.
    err : max |final - desired| over the four joints.
    paper_* : the paper's row of the same number (None where the paper did not publish it).
    """

    pose: int
    part: str
    desired: np.ndarray
    final: np.ndarray
    err: float
    paper_desired: np.ndarray | None = None
    paper_final: np.ndarray | None = None

    @property
    def paper_err(self) -> float | None:
        """The paper's max |final - desired| for this row, degrees (None: not published)."""
        if self.paper_desired is None or self.paper_final is None:
            return None
        return float(np.abs(self.paper_final - self.paper_desired).max())

    @property
    def difference(self) -> float | None:
        """empirobot's max joint error minus the paper's, degrees (negative: smaller)."""
        pe = self.paper_err
        return None if pe is None else self.err - pe


def table3_rows(taught: list[Any], learned: list[LearnedRow]) -> list[PoseRow]:
    """Table 3 row by row: each taught pose's A and B, with the paper's published row of
    the same number beside it (the paper published rows 1, 2, 3, 18 and 19)."""
    paper = paper_rows()
    out = []
    for i, (t, lr) in enumerate(zip(taught, learned, strict=False)):
        for k, (part, desired, final) in enumerate(
            (("A", t.grasp_q, lr.grasp_final), ("B", t.place_q, lr.place_final))
        ):
            pr = paper[part]
            j = pr.rows.index(i + 1) if i + 1 in pr.rows else None
            out.append(
                PoseRow(
                    i + 1,
                    part,
                    np.asarray(desired, dtype=float),
                    np.asarray(final, dtype=float),
                    float(np.asarray(lr.err)[k].max()),
                    None if j is None else pr.desired[j],
                    None if j is None else pr.final[j],
                )
            )
    return out


def signed(v: float | None, digits: int = 2) -> str:
    """A difference for a table cell, with its sign."""
    return "-" if v is None else f"{v:+.{digits}f}"


STAT_ROWS = (
    ("max joint, deg", "max_err_deg", 2),
    ("mean joint, deg", "mean_err_deg", 3),
    ("mean tool, mm", "mean_tool_err_mm", 3),
    ("  grasp, mm", "mean_grasp_err_mm", 3),
    ("  place, mm", "mean_place_err_mm", 3),
    ("max tool, mm", "max_tool_err_mm", 2),
    ("grasped", "grasp_success", 3),
    ("assembled", "assembly_success", 3),
)


def comparison_table(results: ExperimentResults) -> Table:
    """The unseen-scene statistics of every controller side by side."""
    cols = [
        ("paper nets", "paper_nets"),
        ("taught", "unseen_before"),
        ("+ autonomous", "unseen_after"),
        ("calibrated", "geometric_calibrated"),
        ("nominal", "geometric_nominal"),
        ("true", "geometric_true"),
    ]
    rows = []
    for label, key, digits in STAT_ROWS:
        rows.append([label] + [fmt(_stat(results, c, key), digits) for _, c in cols])
    n = results.unseen_before.scenes if results.unseen_before is not None else 0
    return Table(
        ["open loop"] + [c for c, _ in cols],
        rows,
        caption=f"{n} unseen random scenes anywhere in the reachable region",
    )


def _stat(results: ExperimentResults, controller: str, name: str) -> Any:
    scores = results.scores(controller)
    return None if scores is None else getattr(scores, name)


def taught_sections(exp: Any) -> list[Section]:
    """Tables 1-2 (the taught poses) and Table 3 (learned poses), empirobot and the paper
    side by side, row by row where the paper published the row."""
    paper = paper_rows()
    taught, learned = exp.results.taught, exp.results.learned

    def prow(part: str, n: int) -> int | None:
        rows = paper[part].rows
        return rows.index(n) if n in rows else None

    feats, joint_rows = [], []
    for i, t in enumerate(taught):
        j = prow("A", i + 1)
        ours = [fmt(t.a_kx, 1), fmt(t.a_ky, 1), fmt(t.a_angle_deg, 1), fmt(t.b_kx, 1)]
        ours.append(fmt(t.b_ky, 1))
        if j is None:
            theirs = ["", "", "", "", ""]
            pa = pb = ""
        else:
            fa, fb = paper.A.features[j], paper.B.features[j]
            theirs = [*(fmt(float(v), 1) for v in fa), *(fmt(float(v), 1) for v in fb)]
            pa, pb = joints(paper.A.desired[j], 1), joints(paper.B.desired[j], 1)
        feats.append([i + 1, *ours, *theirs])
        joint_rows.append([i + 1, joints(t.grasp_q, 1), pa, joints(t.place_q, 1), pb])
    fh = ["A Kx", "A Ky", "A theta", "B Kx", "B Ky"]
    t12 = Section(
        "Tables 1-2: the taught poses, empirobot beside the paper",
        [
            f"empirobot's {len(taught)} taught poses; the paper published rows"
            f" {', '.join(str(n) for n in paper.A.rows)} of its 19, shown on the same row"
            " (blank: not published).",
            "Features: empirobot's are full-image pixels and degrees, the paper's were in its"
            " 80 x 80 subfield units; A theta is eq. (6) as a heading, its two ends told apart"
            " by the third moment. The poses are different scenes of a different cell, so the"
            " rows compare in kind and range, not number for number: no difference column"
            " here (Table 3 below compares the errors, which do compare).",
        ],
        [
            Table(
                ["pose", *(f"{h} (empirobot)" for h in fh), *(f"{h} (paper)" for h in fh)],
                feats,
                caption="Table 1: image features (Kx, Ky centroid, eq. 2; theta, eq. 6)",
            ),
            Table(
                [
                    "pose",
                    "A joints (empirobot)",
                    "A joints (paper)",
                    "B joints (empirobot)",
                    "B joints (paper)",
                ],
                joint_rows,
                caption="Table 2: desired joints th1 th2 th3 th4 from the teacher, degrees",
            ),
        ],
    )
    rows3 = table3_rows(taught, learned)
    cells = [
        [
            f"{r.pose} {r.part}" if r.part == "A" else r.part,
            joints(r.desired),
            joints(r.final),
            f"{r.err:.4f}",
            "" if r.paper_desired is None else joints(r.paper_desired, 1),
            "" if r.paper_final is None else joints(r.paper_final, 1),
            "" if r.paper_err is None else fmt(r.paper_err, 1),
            "" if r.difference is None else signed(r.difference),
        ]
        for r in rows3
    ]
    paper_errs = [r.paper_err for r in rows3 if r.paper_err is not None]
    ours_on_paper_rows = [r.err for r in rows3 if r.paper_err is not None]
    lead = (
        f"Max joint error: empirobot {exp.results.learned_max_err_deg or 0:.1e} deg over"
        f" all {len(taught)} poses"
    )
    if paper_errs:
        lead += (
            f"; on the paper's published rows empirobot {max(ours_on_paper_rows):.1e} deg, the"
            f" paper {max(paper_errs):.1f} deg (its text: about 1 deg; part B row 2 th3 reads"
            " 7.5 desired and 17.5 final, a 10 deg error, most likely a misprint)."
        )
    t3 = Section(
        "Table 3: learned poses, desired vs final, empirobot beside the paper",
        [
            lead,
            "Difference: empirobot's max joint error minus the paper's on the same row, degrees"
            " (negative: empirobot is closer to its teacher).",
        ],
        [
            Table(
                [
                    "pose, part",
                    "empirobot desired",
                    "empirobot final",
                    "max err",
                    "paper desired",
                    "paper final",
                    "max err",
                    "difference",
                ],
                cells,
                caption="joints th1 th2 th3 th4, degrees",
            )
        ],
        [
            Figure(
                loss_curves_png(exp.robot.nets.initial_curves_),
                "training loss of the two nets (Fig. 7): delta rule, then LM",
            )
        ],
    )
    return [t12, t3]


def _closed_loop_text(results: ExperimentResults) -> str:
    c = results.closed_loop
    if c is None or not c.scenes:
        return ""
    return (
        f"As the robot really runs (camera checks, visual servoing, still learning), on the"
        f" first {c.scenes} of these scenes: {fmt(100 * c.assembly_success, 1)} %"
        f" assembled (judged by the cell's truth), A's grasp point at rest"
        f" {fmt(c.mean_assembly_err_mm, 2)} mm from B's centre on average; its own"
        f" camera test agreed with the truth in {fmt(100 * c.camera_agrees, 1)} %."
    )


def _refused_text(results: ExperimentResults) -> str:
    moved, layouts = results.moved_refused, results.scenes_refused
    parts = [f"{n} x {why}" for why, n in sorted(layouts.items(), key=lambda kv: -kv[1])]
    out = (
        f"Scenes refused: {len(moved)} of the moved taught scenes"
        + (f" ({'; '.join(sorted(set(moved)))})" if moved else "")
        + "; random layouts redrawn while making scenes: "
        + (", ".join(parts) if parts else "none")
        + "."
    )
    return out


def demo_sections(exp: Any, frames: dict[str, Any]) -> list[Section]:
    """The report's sections for a finished `Experiment` (its typed ``results``);
    ``frames`` holds "frame" (a camera frame) and "fig2" (the binary image with blobs)."""
    r: ExperimentResults = exp.results
    secs = []
    secs.append(
        Section(
            "Targets",
            [f"Seed {exp.settings.seed}; the whole demo took {fmt(r.seconds, 1)} s."],
            [Table(["what", "target", "empirobot", "paper", "met"], target_rows(r))],
        )
    )
    secs.append(
        Section(
            "The cell and what the camera sees",
            [
                "The simulated cell's camera frame (640 x 480, BGR) and, as in the paper's Fig. 2,"
                " the binary image with each blob's outline, centroid and principal axis."
            ],
            figures=[
                Figure(image_png(frames["frame"]), "camera frame"),
                Figure(image_png(frames["fig2"]), "binary image, blobs and axes (Fig. 2)"),
            ],
        )
    )
    secs.extend(taught_sections(exp))
    ms = r.moved_scores
    secs.append(
        Section(
            "Tables 4-5: poses moved slightly",
            [
                f"Each taught scene with its parts moved {exp.settings.moved_mm:g} mm and A turned"
                f" up to {exp.settings.moved_deg:g} deg: max joint error"
                f" {fmt(ms and ms.max_err_deg, 3)} deg, mean"
                f" {fmt(ms and ms.mean_err_deg, 3)} deg, mean tool error"
                f" {fmt(ms and ms.mean_tool_err_mm, 3)} mm (the paper: up to 5 deg)."
            ],
        )
    )
    secs.append(
        Section(
            "Unseen scenes: learned vs the geometric baselines",
            [
                "Open loop: the joints chosen from one frame are carried out with no camera"
                " feedback and judged by the cell (on the hobby cell by its geometry: the"
                " fingers' opening and the clearance of B's hole). The geometric controller of"
                " eq. (10)-(11) is scored three ways: calibrated by least squares from the same"
                " taught poses the learner got (camera pose and focal length, servo offsets and"
                " gains, link lengths: what a user would do instead of learning), with the"
                " nominal calibration of cell.toml, and with the cell's hidden truth (the limit,"
                " which no user has).",
                _closed_loop_text(r),
                _refused_text(r),
            ],
            [comparison_table(r)],
        )
    )
    curve = r.curve
    if curve is not None:
        secs.append(
            Section(
                "Autonomous learning",
                [
                    f"{len(curve.success)} episodes with no teacher: the robot tests each phase"
                    " with the camera, corrects a miss by visual servoing (rule 4), and retrains"
                    f" its nets; {r.memory_entries} outputs in the memory of"
                    " reliabilities.",
                    "Left: assembly success and the share of episodes that needed a correction;"
                    " right: the tool error of the output rule 1 chose, before any correction;"
                    " moving averages over 25 episodes.",
                ],
                figures=[
                    Figure(
                        learning_curve_png(curve.assembled, curve.tool_err_mm, curve.corrected),
                        "learning curve",  # figures/learning-curve.png (the README's picture)
                        wide=True,
                    )
                ],
            )
        )
    tmpl = {name: net.templates_ for name, net in exp.robot.identifier.nets.items()}
    secs.append(
        Section(
            "ART-1 templates (Fig. 4)",
            [
                f"One ART-1 network per part, vigilance {exp.robot.identifier.vigilance:g};"
                f" identification accuracy {fmt(r.identification_accuracy, 3)},"
                f" unknown part rejected {fmt(r.unknown_rejected, 3)}.",
                *template_notes(tmpl),
            ],
            figures=[Figure(templates_png(tmpl), "learned templates")],
        )
    )
    return secs


def template_notes(templates: dict[str, np.ndarray]) -> list[str]:
    """Why a part's ART-1 templates look alike: for each part with more than one template,
    how many of the pattern's cells the templates differ in (fewest and most over pairs)."""
    notes = []
    for name, t in templates.items():
        t = np.asarray(t, dtype=bool)
        if len(t) < 2:
            continue
        diffs = [int((t[i] ^ t[j]).sum()) for i in range(len(t)) for j in range(i + 1, len(t))]
        cells, lo, hi = t.shape[1], min(diffs), max(diffs)
        span = f"{lo}" if lo == hi else f"{lo} to {hi}"
        pct = f"{100 * lo / cells:.1f}" if lo == hi else f"{100 * lo / cells:.1f} to"
        pct += "" if lo == hi else f" {100 * hi / cells:.1f}"
        notes.append(
            f"Part {name}'s {len(t)} templates differ in {span} of the {cells} cells"
            f" ({pct} %), so they look alike."
        )
    if notes:
        notes.append(
            "Why: each view of a part is centred on its centroid and turned to its principal"
            " axis (eq. 6) before ART-1 sees it, so every view of one part is nearly the same"
            " pattern; a new template is made only when a view matches every template of the"
            " part below the vigilance, which a few edge and corner cells can do, and a"
            " template is the AND of the views it learned (eq. 9)."
        )
    return notes


def reliability_png(reliabilities: np.ndarray, sources: list[str]) -> bytes:
    """Histogram of the memory's reliabilities by source of the output."""
    from matplotlib.figure import Figure as MplFigure

    from empirobot.report.figures import _fig_png

    fig = MplFigure(figsize=(5.5, 3.4))
    ax = fig.add_subplot(1, 1, 1)
    r = np.asarray(reliabilities, dtype=float)
    src = np.asarray(sources)
    bins = np.linspace(0, 1, 21)
    for name in sorted(set(sources)):
        ax.hist(r[src == name], bins=bins, alpha=0.6, label=name)
    ax.set_xlabel("reliability")
    ax.set_ylabel("outputs in memory")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _fig_png(fig)


def data_sections(store: Any, identifier: Any | None) -> list[Section]:
    """The report of a robot's data folder: what it was taught, its episodes, its memory
    of reliabilities and its ART-1 templates (everything from the store and models)."""
    eps = store.episodes()
    n_taught = store.count("taught")
    success = np.array([float(e["success"]) for e in eps])
    corrected = np.array(
        [float("corrected" in (e["grasp_source"] or "", e["place_source"] or "")) for e in eps]
    )
    last = success[-100:]
    rows = [
        ["taught examples (A and B)", n_taught],
        ["episodes", len(eps)],
        ["assembly success, all", fmt(float(success.mean()) if len(eps) else None, 3)],
        ["assembly success, last 100", fmt(float(last.mean()) if len(eps) else None, 3)],
        [
            "episodes that needed a correction",
            fmt(float(corrected.mean()) if len(eps) else None, 3),
        ],
        ["outputs in memory", store.count("outputs")],
    ]
    notes: dict[str, int] = {}
    for e in eps:
        if e["note"]:
            key = e["note"].split(":")[0]
            notes[key] = notes.get(key, 0) + 1
    tables = [Table(["", "value"], rows)]
    if notes:
        tables.append(Table(["failure", "episodes"], sorted(notes.items()), caption="failures"))
    paragraphs = [f"From {store.path}."]
    if not eps:
        paragraphs.append("No episodes yet (run `empirobot learn`), so no failures and no curve.")
    elif not (success < 1).any():
        paragraphs.append(f"No failures: every one of the {len(eps)} episodes assembled.")
    elif not notes:
        n = int((success < 1).sum())
        paragraphs.append(f"{n} of the {len(eps)} episodes failed; none recorded a reason.")
    secs = [Section("The robot's experience", paragraphs, tables)]
    if len(eps):
        secs.append(
            Section(
                "Learning curve",
                [
                    "Assembly success and the share of episodes that needed a correction, moving"
                    " averages over 25 episodes. No tool-error plot: the tool error is measured"
                    " against the simulated cell's truth, which a data folder does not hold"
                    " (`empirobot demo` draws it)."
                ],
                figures=[
                    Figure(
                        learning_curve_png(success, None, corrected), "learning curve", wide=True
                    )
                ],
            )
        )
    from empirobot.control.empirical import ReliabilityMemory

    memory = ReliabilityMemory(scales={"A": np.ones(3), "B": np.ones(2)})
    if store.count("outputs"):
        store.load_memory(memory)
        secs.append(
            Section(
                "Memory of reliabilities",
                ["Each output the robot carried out, with the reliability rules 2-4 gave it."],
                figures=[
                    Figure(
                        reliability_png(np.array(memory.r), memory.sources),
                        "reliabilities by source",
                    )
                ],
            )
        )
    if identifier is not None and identifier.nets:
        tmpl = {name: net.templates_ for name, net in identifier.nets.items()}
        secs.append(
            Section(
                "ART-1 templates (Fig. 4)",
                template_notes(tmpl),
                figures=[Figure(templates_png(tmpl), "learned templates")],
            )
        )
    return secs
