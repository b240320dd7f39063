"""A rehearsal on the twin: a scripted person runs the unchanged commands as a user would.

`Person(twin)` starts ``python -m empirobot <command> --port P --camera C ...`` as a child
process (stdin and stdout are pipes, so the commands read scripted keys line by line,
empirobot.robot.keys), reads what it prints, and answers as a person at the arm would:
it lays out parts when asked (`Twin.lay_out`), and jogs the arm with the jog keys until
the joint it is moving is where it should be. "Where it should be" is what a person sees
and a program cannot: the cell's true joint angles (`truth.q_true`), aimed at the oracle
teacher's pose (`teacher.grasp_joints` / `place_joints` read through `truth.true_joints`)
or, for the calibration, at 0 deg and the reference angle. The person looks again after
every line of keys (closed loop), like someone watching the arm.

Nothing here reaches into the commands: they see only their stdin, the board's pty and the
camera URL. `rehearse(...)` runs doctor, calibrate, teach and run in turn.
"""

from __future__ import annotations

import contextlib
import os
import queue
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError

JOG_STEPS_DEG: tuple[tuple[str, float], ...] = (("c", 5.0), ("f", 1.0), ("v", 0.2))
CAL_STEPS_US: tuple[tuple[str, int], ...] = (("c", 20), ("f", 2))


class RehearsalError(EmpirobotError):
    """A command on the twin did not do what a person expected (the transcript says what)."""


class _Child:
    """A command in a child process, its output read line by line from a thread."""

    def __init__(self, args: Sequence[str], *, cwd: Path | None, timeout_s: float) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONIOENCODING="utf-8", COLUMNS="200")
        self.args = list(args)
        self.timeout_s = float(timeout_s)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "empirobot", *self.args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            encoding="utf-8",
            cwd=cwd,
            env=env,
        )
        self.lines: list[str] = []
        self.eof = False
        self._q: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def next_line(self) -> str | None:
        """The next line printed (None at the end of the output)."""
        if self.eof:
            return None
        try:
            line = self._q.get(timeout=self.timeout_s)
        except queue.Empty:
            self.kill()
            raise RehearsalError(
                f"`empirobot {' '.join(self.args[:1])}` printed nothing for {self.timeout_s:g} s;"
                f" last lines: {self.lines[-5:]}"
            ) from None
        if line is None:
            self.eof = True
        else:
            self.lines.append(line)
        return line

    def send(self, text: str) -> None:
        """Type `text` and Enter."""
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.write(text + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            pass  # the command ended; its output says why

    def wait(self) -> int:
        """Close stdin, read the rest of the output, return the exit status."""
        if self.proc.stdin is not None:
            with contextlib.suppress(OSError):
                self.proc.stdin.close()
        while self.next_line() is not None:
            pass
        return self.proc.wait(timeout=self.timeout_s)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5)


@dataclass
class Person:
    """A person at the twin: reads a command's output, lays out parts, presses keys.

    twin: a started Twin; workdir: where the commands run (their relative paths);
    timeout_s: how long a command may print nothing before the person gives up.
    `keys` counts the key lines typed; `transcripts` keeps each command's output.
    """

    twin: Any
    workdir: Path = field(default_factory=Path.cwd)
    timeout_s: float = 120.0
    keys: int = 0
    transcripts: dict[str, list[str]] = field(default_factory=dict)
    children: list[_Child] = field(default_factory=list)

    # -- running commands ----------------------------------------------------------
    def start(self, *args: str) -> _Child:
        child = _Child(args, cwd=self.workdir, timeout_s=self.timeout_s)
        self.transcripts[args[0]] = child.lines
        self.children.append(child)
        return child

    def stop(self) -> None:
        """End any command still running (the rehearsal was interrupted)."""
        for child in self.children:
            child.kill()

    def _type(self, child: _Child, text: str) -> None:
        self.keys += 1
        child.send(text)

    def doctor(self) -> tuple[int, list[str]]:
        """`empirobot doctor --port P --camera C`; returns (status, output lines)."""
        child = self.start("doctor", "--port", self.twin.port, "--camera", self.twin.camera)
        return child.wait(), child.lines

    # -- jogging in degrees (teach, the teacher screen) -----------------------------
    def _screen(self, child: _Child) -> list[str]:
        """Read to the end of the next screen (a rich panel); returns its lines."""
        out: list[str] = []
        while True:
            line = child.next_line()
            if line is None:
                raise RehearsalError(f"the command ended while a screen was expected: {out[-5:]}")
            out.append(line)
            if line.startswith("╰"):
                return out

    def jog_to(self, child: _Child, target_true: np.ndarray) -> None:
        """Jog the joints until their true angles are within half the finest step of
        `target_true` (4,) deg, the way a careful person does it: in rounds, each joint a
        step or two toward its target per round (the arm comes down gradually instead of
        sweeping one link through the table), joints that lift the arm first; coarse
        steps never overshoot, the finest steps round."""
        truth = self.twin.cell.truth
        target = np.asarray(target_true, float)
        last = len(JOG_STEPS_DEG) - 1
        for k, (step_key, step) in enumerate(JOG_STEPS_DEG):
            cap = 2 if k == 0 else 20
            for _ in range(60):
                err = target - truth.q_true
                counts = np.abs(err) / step
                n = np.rint(counts) if k == last else np.floor(counts)
                n = np.minimum(n, cap).astype(int)
                if not n.any():
                    break
                lifting = [j for j in (1, 2, 3) if err[j] < 0]
                order = [*lifting, 0, *(j for j in (3, 2, 1) if j not in lifting)]
                for j in order:
                    if n[j]:
                        self._type(
                            child, f"{j + 1}{step_key}" + ("+" if err[j] > 0 else "-") * n[j]
                        )
                        self._screen(child)
        self._take_up_base(child, float(target[0]))

    def _take_up_base(self, child: _Child, target: float) -> None:
        """End the base's jog turning counter-clockwise (+), as the learning robot ends
        every base move, so the gears' play is taken up on the side the robot will use:
        a degree below, then up in very fine steps until the base is at `target`."""
        truth = self.twin.cell.truth
        self._type(child, "1f-")
        self._screen(child)
        step = JOG_STEPS_DEG[-1][1]
        for _ in range(10):
            n = min(round((target - float(truth.q_true[0])) / step), 20)
            if n <= 0:
                return
            self._type(child, "1v" + "+" * n)
            self._screen(child)

    def _targets(self, phase: str) -> np.ndarray:
        cell = self.twin.cell
        with self.twin._lock:
            q = cell.teacher.grasp_joints("A") if phase == "A" else cell.teacher.place_joints("B")
            return cell.truth.true_joints(q)

    # -- commands ----------------------------------------------------------------------
    def calibrate(self, cell: Path, joints: Sequence[str]) -> tuple[int, list[str]]:
        """`empirobot calibrate --port P --cell CELL`, jogging `joints` and skipping the
        others; returns (status, output lines)."""
        from empirobot.config import JOINTS

        child = self.start("calibrate", "--port", self.twin.port, "--cell", str(cell))
        prompt = re.compile(r"jog until (\w+) is at ([+-]?\d+(?:\.\d+)?) deg")
        while True:
            line = child.next_line()
            if line is None:
                break
            if line.startswith("y: make these changes too"):
                self._type(child, "y")  # the person follows the advice
                continue
            m = prompt.search(line)
            if not m:
                continue
            name, angle = m.group(1), float(m.group(2))
            self._expect(child, 1)  # "channel C at X us (...)": the jog's first move is done
            if name not in joints:
                self._type(child, "s")
                continue
            self._jog_pulses(child, JOINTS.index(name), angle)
            self._type(child, "")  # Enter: this is the pose
        return child.wait(), child.lines

    def _jog_pulses(self, child: _Child, j: int, target: float) -> None:
        """Calibration jog of joint j (pulse steps) until its true angle is at `target`."""
        truth = self.twin.cell.truth
        gain = self.twin.config.servos[self._joint(j)].us_per_deg  # the person's guess
        polarity = 1  # + raises the angle, until the arm shows otherwise
        last = "+"
        for step_key, step_us in CAL_STEPS_US:
            self._type(child, step_key)
            self._expect(child, 1, "  step ")
            step_deg = step_us / gain
            for _ in range(8):
                err = target - float(truth.q_true[j])
                n = min(round(abs(err) / step_deg), 60)
                if n == 0:
                    break
                key = "+" if err * polarity > 0 else "-"
                self._type(child, key * n)
                self._expect(child, n)
                last = key
                after = target - float(truth.q_true[j])
                if abs(after) > abs(err) and (after > 0) == (err > 0):
                    polarity = -polarity  # the joint went the other way: + lowers the angle
        up = "+" if polarity > 0 else "-"
        if last != up:  # end on a move up, so the gears' play is taken up the same way
            down = "-" if up == "+" else "+"
            self._type(child, down * 3)
            self._expect(child, 3)
            self._type(child, up * 3)
            self._expect(child, 3)

    @staticmethod
    def _expect(child: _Child, n: int, start: str = "  channel ") -> None:
        """Read until `n` lines starting with `start` (or saying a step was not moved)."""
        seen = 0
        while seen < n:
            line = child.next_line()
            if line is None:
                raise RehearsalError(f"calibrate ended early: {child.lines[-5:]}")
            seen += line.startswith(start) or "not moved" in line

    def _joint(self, j: int) -> str:
        from empirobot.config import JOINTS

        return JOINTS[j]

    def teach(self, cell: Path, out: Path, examples: int) -> tuple[int, list[str]]:
        """`empirobot teach --arm ssc32 ...`: teach `examples` scenes (the grasp of A, the
        place on B, then a new scene laid out and a new look); returns (status, output)."""
        child = self.start(
            "teach", "--arm", "ssc32", "--port", self.twin.port, "--camera", self.twin.camera,
            "--cell", str(cell), "--out", str(out),
        )  # fmt: skip
        self._screen(child)
        for i in range(examples):
            if i > 0:
                self.twin.lay_out(f"teach scene {i + 1}")
                self._type(child, "h")
                self._screen(child)
            for part in ("A", "B"):
                self.jog_to(child, self._targets(part))
                self._type(child, part.lower())
                self._screen(child)
        self._type(child, "q")
        return child.wait(), child.lines

    def run(self, cell: Path, data: Path, episodes: int, teach: int) -> tuple[int, list[str]]:
        """`empirobot run --arm ssc32 ... --teacher`: lays out each scene when asked and
        shows the poses on the teacher screen; returns (status, output lines)."""
        child = self.start(
            "run", "--arm", "ssc32", "--port", self.twin.port, "--camera", self.twin.camera,
            "--cell", str(cell), "--data", str(data), "--episodes", str(episodes),
            "--teach", str(teach), "--teacher",
        )  # fmt: skip
        ask = re.compile(r"^(.*): lay parts A and B apart in view, then Enter")
        while True:
            line = child.next_line()
            if line is None:
                break
            m = ask.search(line)
            if m:
                self.twin.lay_out(m.group(1))
                self._type(child, "")
            elif line.startswith("╭") and "teacher: show the" in line:
                part = "A" if "grasp of A" in line else "B"
                while not child.lines[-1].startswith("╰"):
                    child.next_line()
                self.jog_to(child, self._targets(part))
                self._type(child, "")  # Enter alone: this is the pose
        return child.wait(), child.lines


ERROR_ANGLES_DEG: tuple[float, ...] = (-45.0, -30.0, -15.0, 0.0, 15.0, 30.0, 45.0)


@dataclass(frozen=True)
class JointCalibration:
    """How far a joint goes from where its calibration sends it, on the twin, deg: the
    joint commanded through the calibration to each of ERROR_ANGLES_DEG (the others at
    home; each target approached from 5 deg below, as the person ends each jog, so that
    the gears' play is taken up the same way), the true angle read from the cell's truth."""

    joint: str
    hidden_offset_deg: float  # the servo offset the twin hid (commanded - true, nominal)
    centre_error_deg: float  # |true angle reached| when commanded to 0 deg
    error_deg: float  # the largest |true - commanded| over ERROR_ANGLES_DEG
    nominal_centre_error_deg: float  # the same at 0 deg through the nominal calibration
    gain_us_per_deg: float  # the calibrated gain
    hidden_gain_us_per_deg: float  # the servo's true (hidden) gain, at its pot's middle


def calibration_errors(twin: Any, config: Any, joints: Sequence[str]) -> list[JointCalibration]:
    """Measure the calibration of `joints` in `config` on the twin's cell (see
    JointCalibration); the cell's arm is put back where the board has it afterwards."""
    from empirobot.config import JOINTS
    from empirobot.errors import MoveRefused
    from empirobot.robot.servo import angle_to_pulse

    cell = twin.cell
    nominal = twin.config.servo_list()
    out = []
    with twin._lock:
        home = cell.arm.pulses().copy()

        def reached(j: int, angle: float, cal: Any) -> float | None:
            p, before = home.copy(), home.copy()
            try:
                p[j] = angle_to_pulse(angle, cal)
                before[j] = angle_to_pulse(angle - 5.0 * cal.sign, cal)
                cell.arm.move_pulses(home)
                cell.arm.move_pulses(before)  # arrive from below: the gears' play taken up
                cell.arm.move_pulses(p)
            except MoveRefused:  # beyond the pulse range, or into the table: not measured
                return None
            return float(cell.truth.q_true[j])

        for name in joints:
            j = JOINTS.index(name)
            new = config.servos[name]
            errs = {}
            for a in ERROR_ANGLES_DEG:
                got = reached(j, a, new)
                if got is not None:
                    errs[a] = abs(got - a)
            at_zero = reached(j, 0.0, nominal[j])
            out.append(
                JointCalibration(
                    name,
                    float(cell.truth.servo_offsets_deg[j]),
                    errs.get(0.0, float("nan")),
                    max(errs.values(), default=float("nan")),
                    abs(at_zero) if at_zero is not None else float("nan"),
                    float(new.us_per_deg),
                    float(cell.truth.servos[j].us_per_deg),
                )
            )
        twin._applied = None  # back to the board's pulses
        twin._sync()
    return out


@dataclass(frozen=True)
class Rehearsal:
    """What a rehearsal did and measured."""

    doctor_status: int
    calibration: tuple[JointCalibration, ...]
    taught_rows: int  # taught examples (scenes) teach wrote
    taught_markers: tuple[int, int]  # of them, where the marker was seen at (grasp, place)
    run_status: int
    run_summary: str  # the run's last line ("N/M assemblies succeeded; ...")
    episodes_assembled: int  # episodes whose scene the truth saw assembled
    episodes: int
    report: Any  # TwinReport
    keys: int
    seconds: float
    transcripts: dict[str, list[str]]

    def summary(self) -> str:
        """The rehearsal in one line: the episodes the truth saw assembled, keys, time."""
        return (
            f"episodes assembled by the twin's truth: {self.episodes_assembled}/"
            f"{self.episodes}; {self.keys} key lines typed; {self.seconds:.0f} s"
        )


def rehearse(
    twin: Any,
    workdir: Path,
    *,
    calibrate: Sequence[str] = ("base", "shoulder", "elbow", "wrist"),
    teach_examples: int = 2,
    teach_scenes: int = 6,
    episodes: int = 20,
    timeout_s: float = 120.0,
    say: Callable[[str], None] | None = None,
) -> Rehearsal:
    """doctor, calibrate (`calibrate` joints), teach (`teach_examples` scenes), run (teaches
    `teach_scenes` scenes with --teacher, then `episodes` episodes) on a started twin, by a
    scripted Person, in `workdir` (cell.toml, taught.csv, data/ and each command's output,
    <command>.log, are written there)."""
    from empirobot.config import save_cell_config

    t0 = time.monotonic()
    say = say or (lambda s: None)
    workdir.mkdir(parents=True, exist_ok=True)
    person = Person(twin, workdir=workdir, timeout_s=timeout_s)
    cell = workdir / "cell.toml"
    if not cell.exists():  # the user's cell.toml: the twin's nominal cell, nothing hidden
        save_cell_config(cell, twin.config)
    try:
        return _rehearse(person, twin, workdir, calibrate, teach_examples, teach_scenes, episodes,
                         say, t0)  # fmt: skip
    finally:
        person.stop()


def _rehearse(
    person: Person,
    twin: Any,
    workdir: Path,
    calibrate: Sequence[str],
    teach_examples: int,
    teach_scenes: int,
    episodes: int,
    say: Callable[[str], None],
    t0: float,
) -> Rehearsal:
    from empirobot.config import load_cell_config
    from empirobot.taught import read_taught_csv

    cell = workdir / "cell.toml"
    status, lines = person.doctor()
    say(f"doctor: exit {status}; " + (lines[-1] if lines else ""))
    cal: list[JointCalibration] = []
    if calibrate:
        c_status, c_lines = person.calibrate(cell, calibrate)
        if c_status != 0:
            raise RehearsalError("calibrate failed: " + " | ".join(c_lines[-5:]))
        cal = calibration_errors(twin, load_cell_config(cell), calibrate)
        for c in cal:
            say(
                f"calibrate {c.joint}: at 0 deg off by {c.centre_error_deg:.2f} deg (uncalibrated "
                f"{c.nominal_centre_error_deg:.2f}), at most {c.error_deg:.2f} deg over -45..45 "
                f"deg; the twin hid an offset of {c.hidden_offset_deg:+.2f} deg; gain "
                f"{c.gain_us_per_deg:.2f} us/deg (hidden {c.hidden_gain_us_per_deg:.2f})"
            )
    taught = workdir / "taught.csv"
    rows, markers = 0, (0, 0)
    if teach_examples:
        t_status, t_lines = person.teach(cell, taught, teach_examples)
        if t_status != 0:
            raise RehearsalError("teach failed: " + " | ".join(t_lines[-5:]))
        examples = read_taught_csv(taught)
        rows = len(examples)
        markers = (
            sum(e.saw_grasp_marker for e in examples),
            sum(e.saw_place_marker for e in examples),
        )
        say(
            f"teach: {rows} example(s) in {taught.name}, the marker seen at {markers[0]} "
            f"grasp(s) and {markers[1]} place(s)"
        )
    r_status, r_lines = (0, [])
    summary = ""
    if episodes:
        r_status, r_lines = person.run(cell, workdir / "data", episodes, teach_scenes)
        summary = next((ln for ln in reversed(r_lines) if "assemblies succeeded" in ln), "")
        if r_status != 0:
            raise RehearsalError("run failed: " + " | ".join(r_lines[-5:]))
        say(f"run: {summary}")
    report = twin.report()
    for name, lines in person.transcripts.items():  # what the person saw, command by command
        (workdir / f"{name}.log").write_text("\n".join(lines) + "\n", encoding="utf-8")
    eps = [s for s in report.scenes if s.label.startswith("episode")]
    return Rehearsal(
        doctor_status=status,
        calibration=tuple(cal),
        taught_rows=rows,
        taught_markers=markers,
        run_status=r_status,
        run_summary=summary,
        episodes_assembled=sum(s.assembled for s in eps),
        episodes=len(eps),
        report=report,
        keys=person.keys,
        seconds=time.monotonic() - t0,
        transcripts=person.transcripts,
    )
