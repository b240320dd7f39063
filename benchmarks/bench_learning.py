"""The honest proof: the learner against the strongest classical baseline on the hobby cell.

For each seed and each number of taught poses, the paper's experiment on the hobby cell
(`empirobot.learning.experiment.Experiment`, a person-like teacher): the learner's open-loop
tool error before and after the autonomous episodes beside the geometric controller
calibrated by least squares from the same taught poses (and the nominal and true bounds),
first-try (open-loop) assembly before and after, assembly as the robot really runs, the
moved poses' max joint error and the time. Targets (issue: the honest proof): learner after
/ calibrated <= 0.8 (19 and 10 taught poses), assembly as it runs >= 99 %, the autonomous
episodes never make it worse, moved <= 1 deg, the whole demo <= 90 s.

Run: .venv/bin/python benchmarks/bench_learning.py [--seeds 0 1] [--taught 19 10]
     [--unseen 500] [--episodes 300] [--closed 500] [--profile hobby]
"""

from __future__ import annotations

import argparse
import time


def run(seed: int, taught: int, unseen: int, episodes: int, closed: int, profile: str) -> dict:
    from empirobot.config import CellConfig
    from empirobot.learning.experiment import Experiment, ExperimentSettings

    settings = ExperimentSettings(
        seed=seed, n_taught=taught, n_unseen=unseen, n_autonomous=episodes,
        n_closed_loop=min(closed, unseen),
    )  # fmt: skip
    t0 = time.perf_counter()
    exp = Experiment(settings, config=CellConfig.for_profile(profile))
    exp.run()
    s = exp.summary()
    s["wall_seconds"] = time.perf_counter() - t0
    return s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--taught", type=int, nargs="+", default=[19, 10])
    ap.add_argument("--unseen", type=int, default=500)
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--closed", type=int, default=500)
    ap.add_argument("--profile", default="hobby", choices=["hobby", "benign"])
    a = ap.parse_args()
    head = (
        f"{'seed':>4} {'taught':>6} | {'learner':>7} {'+auto':>6} {'calib.':>6} {'nomin.':>6}"
        f" {'true':>5} | {'ratio':>5} {'before':>6} | {'1st try':>7} {'after':>6} {'calib':>6}"
        f" | {'as runs':>7} | {'moved':>5} | {'s':>5}"
    )
    print(f"{a.profile} cell, {a.unseen} unseen scenes, {a.episodes} autonomous episodes;"
          " open-loop mean tool error in mm, ratio = learner after / calibrated")  # fmt: skip
    print(head)
    print("-" * len(head))
    rows = []
    for seed in a.seeds:
        for taught in a.taught:
            s = run(seed, taught, a.unseen, a.episodes, a.closed, a.profile)
            rows.append(s)
            b, af = s["unseen_before"], s["unseen_after"]
            cal, nom, tru = s["geometric_calibrated"], s["geometric_nominal"], s["geometric_true"]
            print(
                f"{seed:>4} {taught:>6} | {b['mean_tool_err_mm']:>7.3f}"
                f" {af['mean_tool_err_mm']:>6.3f} {cal['mean_tool_err_mm']:>6.3f}"
                f" {nom['mean_tool_err_mm']:>6.2f} {tru['mean_tool_err_mm']:>5.2f} |"
                f" {s['learner_vs_calibrated']:>5.2f} {s['learner_vs_calibrated_before']:>6.2f} |"
                f" {100 * b['assembly_success']:>6.1f}% {100 * af['assembly_success']:>5.1f}%"
                f" {100 * cal['assembly_success']:>5.1f}% |"
                f" {100 * s['closed_loop']['assembly_success']:>6.1f}% |"
                f" {s['moved_max_err_deg']:>5.2f} | {s['seconds']:>5.1f}",
                flush=True,
            )
    ratios = [r["learner_vs_calibrated"] for r in rows]
    closed = [r["closed_loop"]["assembly_success"] for r in rows]
    worse = [
        r for r in rows
        if r["unseen_after"]["mean_tool_err_mm"] > r["unseen_before"]["mean_tool_err_mm"]
    ]  # fmt: skip
    print(
        f"\nlearner / calibrated: {min(ratios):.2f}..{max(ratios):.2f} (target <= 0.8);"
        f" assembled as it runs: {100 * min(closed):.1f}..{100 * max(closed):.1f} % (target >= 99);"
        f" runs where the autonomous episodes made the mean worse: {len(worse)} of {len(rows)};"
        f" moved max {max(r['moved_max_err_deg'] for r in rows):.2f} deg (target <= 1);"
        f" demo time {min(r['seconds'] for r in rows):.0f}..{max(r['seconds'] for r in rows):.0f} s"
        " (target <= 90)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
