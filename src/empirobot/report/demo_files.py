"""What `empirobot demo` writes into its folder: report.html, figures/<caption>.png (each
figure of the report, e.g. figures/learning-curve.png) and summary.json (the typed
results of `empirobot.learning.results` as JSON)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.modelfile import atomic_write_bytes, atomic_write_text
from empirobot.report.html import Section, write_report
from empirobot.report.robot_report import demo_sections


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
