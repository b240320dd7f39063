"""The report files: what `empirobot demo` writes into its folder (report.html,
figures/<caption>.png for each figure of the report, e.g. figures/learning-curve.png, and
summary.json, the typed results of `empirobot.learning.results` as JSON), and the HTML
report of a robot's data folder (`empirobot report`)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError
from empirobot.modelfile import atomic_write_bytes, atomic_write_text, check_output_path
from empirobot.nets.part_identifier import PartIdentifier
from empirobot.report.html import Section, write_report
from empirobot.report.robot_report import data_sections, demo_sections
from empirobot.store import ExperienceStore


def json_ready(obj: Any) -> Any:
    """``obj`` with numpy arrays and scalars turned into lists and Python numbers."""
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.floating | np.integer):
        return obj.item()
    return obj


def write_figures(folder: Path, sections: list[Section]) -> None:
    """Each figure of the report also as a PNG file, named after its caption."""
    for sec in sections:
        for fig in sec.figures:
            name = re.sub(r"[^a-z0-9]+", "-", fig.caption.lower()).strip("-")[:40] or "figure"
            atomic_write_bytes(folder / f"{name}.png", fig.data())


def write_demo(out: Path, exp: Any, frames: dict[str, Any]) -> list[Path]:
    """Write a finished `Experiment`'s report, figures and summary into ``out``; returns
    the report's and the summary's paths."""
    sections = demo_sections(exp, frames)
    report = write_report(out / "report.html", "empirobot demo", sections)
    write_figures(out / "figures", sections)
    summary = out / "summary.json"
    atomic_write_text(summary, json.dumps(json_ready(exp.summary()), indent=2))
    return [Path(report), summary]


def write_folder_report(data: Path, out: Path | None = None) -> Path:
    """The HTML report of the data folder ``data`` (its experience, learning curve, memory
    and ART-1 templates) at ``out`` (default DATA/experience-report.html). The folder is
    only read: it may be read-only, or in use by a running `learn`."""
    db = data / "experience.sqlite3"
    if not db.is_file():
        raise EmpirobotError(f"{data}: no experience.sqlite3 here; run `empirobot learn` first")
    target = out or data / "experience-report.html"
    check_output_path(target, suffixes=(".html",), inputs=(db,), option="--out")
    parts = data / "models" / "parts.npz"
    identifier = PartIdentifier.load(parts) if parts.is_file() else None
    with ExperienceStore(db, readonly=True) as store:
        sections = data_sections(store, identifier)
    return write_report(target, f"empirobot report: {data}", sections)
