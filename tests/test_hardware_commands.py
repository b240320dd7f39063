"""teach, doctor and calibrate driven by scripted stdin, on the fake SSC-32 over a pty."""

import csv
import os
import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from empirobot.config import load_cell_config
from empirobot.hardware import jog
from empirobot.robot.ssc32_emulator import FakeSSC32
from empirobot.robot.webcam import ImageFolderCamera
from waiting import eventually

pytest.importorskip("serial")

SAMPLE = Path(__file__).resolve().parents[1] / "src" / "empirobot" / "data" / "sample_frame.png"
runner = CliRunner()


@pytest.fixture
def board():
    with FakeSSC32(time_scale=0.05) as b:
        b.path = b.serve_pty()
        yield b


@pytest.fixture
def frames(tmp_path: Path) -> Path:
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(3):
        shutil.copy(SAMPLE, folder / f"frame_{i:02d}.png")
    return folder


def _text(result) -> str:
    """The output with rich's line wrapping undone."""
    return " ".join(result.output.split())


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_teach_writes_one_taught_example_per_scene(
    hardware_app, board, frames, tmp_path: Path
) -> None:
    """A scene's grasp of A and place on B are one row of the one taught-pose CSV (the
    format of `sim teach`), the features those of the look; a second session appends."""
    from empirobot.control.neurovision import features_a, features_b
    from empirobot.learning.teaching import TAUGHT_COLUMNS, read_taught_csv
    from empirobot.vision import perceive

    out = tmp_path / "taught.csv"
    args = ["teach", "--arm", "ssc32", "--port", board.path, "--camera", str(frames)]
    keys = "1---a\n2+++f++b\ngg\nq\n"
    result = runner.invoke(hardware_app, [*args, "--out", str(out)], input=keys)
    assert result.exit_code == 0, result.output
    assert "SSC32-V2.50USB" in _text(result)
    assert "taught 1 example(s), appended to" in _text(result)
    rows = _rows(out)
    assert tuple(rows[0]) == TAUGHT_COLUMNS and len(rows) == 1
    row = rows[0]
    assert re.fullmatch(r"arm:ssc32:\d{8}T\d{6}Z:1", row["scene"])
    # A is the hammer of the sample frame, B the square frame (the largest blob), as the
    # learning robot perceives them: net A's inputs (heading) and net B's
    blobs = [b for b in perceive(cv2.imread(str(SAMPLE))).blobs if not b.touches_border]
    want = [*features_a(blobs[1]), *features_b(blobs[0])]
    got = [float(row[c]) for c in ("a_kx", "a_ky", "a_angle_deg", "b_kx", "b_ky")]
    np.testing.assert_allclose(got, want, atol=1e-3)
    assert float(row["a_kx"]) == pytest.approx(226.5, abs=0.5)
    assert float(row["a_area"]) == pytest.approx(blobs[1].area)
    # base 90 - 3 * 5 = 75 deg; shoulder -10 at the grasp, -10 + 15 + 2 = 7 at the place
    grasp = [float(row[f"grasp_th{k}"]) for k in range(1, 5)]
    place = [float(row[f"place_th{k}"]) for k in range(1, 5)]
    assert grasp == [75.0, -10.0, -20.0, 0.0] and place == [75.0, 7.0, -20.0, 0.0]
    # no red marker in the replayed frames: not seen, left empty; the person's assembly
    assert row["marker_grasp_u"] == row["marker_place_v"] == "" and row["assembled"] == "1"
    # q sent the arm home: base back at 2500 us, gripper open (1200 us)
    assert board.pulse(0) == 2500 and board.pulse(4) == 1200
    # a second session appends, the rows there kept byte for byte (here edited by hand)
    before = out.read_text().replace(".0000,", ".0,")
    out.write_text(before)
    result = runner.invoke(hardware_app, [*args, "--out", str(out)], input="a\n2+b\nq\n")
    assert result.exit_code == 0, result.output
    assert out.read_text().startswith(before)
    back = read_taught_csv(out)
    assert len(back) == 2 and back[1].place_q[1] == -5.0


def test_teach_a_grasp_without_its_place_is_not_written(
    hardware_app, board, frames, tmp_path: Path
) -> None:
    out = tmp_path / "taught.csv"
    args = ["teach", "--arm", "ssc32", "--port", board.path, "--camera", str(frames)]
    keys = "b\na\n1-a\nh\nb\n1-a\n1-b\na\nq\n"
    result = runner.invoke(hardware_app, [*args, "--out", str(out)], input=keys)
    assert result.exit_code == 0, result.output
    text = _text(result)
    assert "show the grasp of A first (a), then the place on B (b)" in text
    assert "recorded the grasp of A again at [85.0, -10.0, -20.0, 0.0] deg" in text
    assert "look 2: saw B, A (the grasp of A shown before was dropped)" in text
    assert "the scene of look 2 is taught: lay out a new one, then h" in text
    (row,) = _rows(out)  # the scene of look 2 only, its grasp at 85 deg, the place at 80
    assert row["scene"].endswith(":2") and (row["grasp_th1"], row["place_th1"]) == (
        "85.0000",
        "80.0000",
    )


def _jog(q0: list[float], q: list[float]) -> tuple[str, list[float]]:
    """The coarse (5 deg) jog keys from q0 to about q, joint by joint, and where they end."""
    keys, end = "", list(q0)
    for j, (a, b) in enumerate(zip(q0, q, strict=True)):
        n = round((b - a) / 5.0)
        keys += f"c{j + 1}" + ("+" if n > 0 else "-") * abs(n)
        end[j] = a + 5.0 * n
    return keys, end


def test_teach_records_what_the_learning_robot_records(hardware_app, tmp_path: Path) -> None:
    """On the simulated cell, teach's row is what LearningRobot.teach records for the same
    poses on the same scene: the look's features and the marker seen at each pose."""
    from empirobot.backends import make_cell
    from empirobot.config import default_cell_config
    from empirobot.learning.robot import LearningRobot
    from empirobot.learning.teaching import read_taught_csv

    cell = make_cell(default_cell_config(), seed=0)
    home = [90.0, -10.0, -20.0, 0.0]
    qa, qb = cell.teacher.grasp_joints("A"), cell.teacher.place_joints("B")
    out = tmp_path / "sim.csv"
    to_a, at_a = _jog(home, list(qa))
    to_b, _ = _jog(at_a, list(qb))
    keys = f"{to_a}a{to_b}b"
    result = runner.invoke(hardware_app, ["teach", "--out", str(out)], input=f"{keys}\nq\n")
    assert result.exit_code == 0, result.output
    (row,) = read_taught_csv(out)
    assert row.scene.startswith("arm:sim:")
    assert row.saw_grasp_marker and row.saw_place_marker, result.output[-1500:]

    class Shows:  # the poses the person showed
        def grasp_joints(self, part):
            return row.grasp_q

        def place_joints(self, part):
            return row.place_q

    robot = LearningRobot(cell.arm, cell.camera, cell.config)
    robot.teach(Shows(), scene="the same scene")
    e = robot.taught[0]
    np.testing.assert_allclose(row.xa, e.xa, atol=1e-3)
    np.testing.assert_allclose(row.xb, e.xb, atol=1e-3)
    assert row.a_area == pytest.approx(e.a_area)
    np.testing.assert_allclose(row.marker_grasp_px, e.marker_grasp_px, atol=1.0)
    np.testing.assert_allclose(row.marker_place_px, e.marker_place_px, atol=1.0)


def test_teach_csv_trains_a_net_and_is_no_sim_scene(
    hardware_app, board, frames, tmp_path: Path
) -> None:
    """bpnet train reads what teach wrote; learn --taught-csv says it cannot replay it."""
    from empirobot.cli import app

    out = tmp_path / "taught.csv"
    args = ["teach", "--arm", "ssc32", "--port", board.path, "--camera", str(frames)]
    keys = "".join(f"1{'-' * k}a2+b\nh\n" for k in range(1, 5)) + "q\n"
    result = runner.invoke(hardware_app, [*args, "--out", str(out)], input=keys)
    assert result.exit_code == 0, result.output
    assert len(_rows(out)) == 4
    train = ["bpnet", "train", str(out), "--inputs", "a_kx,a_ky,a_angle_deg"]
    train += ["--outputs", "grasp_th1,grasp_th2,grasp_th3,grasp_th4", "--epochs", "50"]
    result = runner.invoke(app, [*train, "--model", str(tmp_path / "a.npz")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "a.npz").exists()
    learn = ["learn", "--episodes", "1", "--data", str(tmp_path / "d"), "--taught-csv", str(out)]
    result = runner.invoke(app, learn)
    assert result.exit_code == 1
    assert "was taught on a real arm (empirobot teach)" in _text(result)
    assert "Traceback" not in result.output
    assert not (tmp_path / "d").exists()  # refused before anything was written


def test_teach_refusals_are_messages(hardware_app, board, frames, tmp_path: Path) -> None:
    args = ["teach", "--arm", "ssc32", "--port", board.path, "--camera", str(frames)]
    result = runner.invoke(
        hardware_app, [*args, "--out", str(tmp_path / "t.csv")], input="1+\nx\nq\n"
    )
    assert result.exit_code == 0, result.output
    assert "base would leave its limits [-90, 90]: not moved" in _text(result)
    assert "unknown key 'x'" in _text(result)
    assert "nothing taught" in _text(result) and not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("a,b\n1,2\n", "not a taught-pose CSV (missing columns scene, a_kx"),
        (  # the old teach format, one row per pose
            "part,look,kx_px,ky_px,theta_deg,heading_deg,area_px,q_base_deg\nA,1,1,2,3,4,5,6\n",
            "its columns are part, look, kx_px",
        ),
        (None, "line 3, a_kx: not a number: 'x'"),  # a damaged row: never appended to
    ],
)
def test_teach_refuses_a_foreign_csv(hardware_app, tmp_path: Path, text, message) -> None:
    from empirobot.learning.teaching import TAUGHT_COLUMNS

    out = tmp_path / "other.csv"
    if text is None:
        row = ["arm:sim:1:1", *["1"] * (len(TAUGHT_COLUMNS) - 1)]
        text = ",".join(TAUGHT_COLUMNS) + "\n" + ",".join(row) + "\n"
        text += ",".join([row[0], "x", *row[2:]]) + "\n"
    out.write_text(text)
    result = runner.invoke(hardware_app, ["teach", "--out", str(out)], input="1-a2+b\nq\n")
    assert result.exit_code == 1
    assert message in _text(result)
    assert "a taught-pose CSV has scene, a_kx" in _text(result) or text.startswith("scene")
    assert out.read_text() == text


def test_teach_dead_board_is_a_clear_error(hardware_app, frames, tmp_path: Path) -> None:
    with FakeSSC32("dead") as dead:
        path = dead.serve_pty()
        args = ["teach", "--arm", "ssc32", "--port", path, "--camera", str(frames)]
        result = runner.invoke(hardware_app, [*args, "--out", str(tmp_path / "t.csv")], input="q\n")
        assert eventually(lambda: "STOP 4" in dead.lines)
    assert result.exit_code == 1
    assert "did not answer the version query" in _text(result)


def test_ctrl_c_in_teach_stops_the_arm(hardware_app, board, frames, tmp_path, monkeypatch) -> None:
    real = ImageFolderCamera.capture
    calls = []

    def capture(self):
        calls.append(1)
        if len(calls) > 1:
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(ImageFolderCamera, "capture", capture)
    args = ["teach", "--arm", "ssc32", "--port", board.path, "--camera", str(frames)]
    result = runner.invoke(
        hardware_app, [*args, "--out", str(tmp_path / "t.csv")], input="1-\nh\nq\n"
    )
    assert result.exit_code == 130
    assert "interrupted" in _text(result)
    assert eventually(lambda: board.lines[-5:] == [f"STOP {c}" for c in (0, 1, 2, 3, 4)])


def test_doctor_all_good(hardware_app, board, frames) -> None:
    result = runner.invoke(hardware_app, ["doctor", "--port", board.path, "--camera", str(frames)])
    assert result.exit_code == 0, result.output
    assert "ok board answers VER: SSC32-V2.50USB" in _text(result)
    assert "small move and back" in _text(result)
    assert "threshold 128 (Otsu" in _text(result) and "2 part(s)" in _text(result)
    assert "all checks passed" in _text(result)
    moves = [ln for ln in board.lines if ln.startswith("#0P")]
    assert len(moves) >= 2  # out and back


def test_doctor_says_what_is_wrong(hardware_app, tmp_path: Path) -> None:
    dark = tmp_path / "dark"
    dark.mkdir()
    cv2.imwrite(str(dark / "f.png"), np.full((480, 640, 3), 10, np.uint8))
    with FakeSSC32("dead") as dead:
        path = dead.serve_pty()
        result = runner.invoke(hardware_app, ["doctor", "--port", path, "--camera", str(dark)])
    assert result.exit_code == 1
    assert "FAIL board: the SSC-32 did not answer the version query" in _text(result)
    assert "FAIL brightness: mean grey 10: lights off or lens cap?" in _text(result)
    one = tmp_path / "one"
    one.mkdir()
    img = np.full((480, 640, 3), 220, np.uint8)
    cv2.rectangle(img, (100, 100), (200, 200), (30, 30, 30), -1)
    cv2.imwrite(str(one / "f.png"), img)
    result = runner.invoke(hardware_app, ["doctor", "--camera", str(one)])
    assert result.exit_code == 1
    assert "expected parts A and B, found 1" in _text(result)
    result = runner.invoke(hardware_app, ["doctor"])
    assert result.exit_code == 1 and "needs --port, --camera, --data" in _text(result)


def test_calibrate_records_centre_and_gain(hardware_app, board, tmp_path: Path) -> None:
    cell = tmp_path / "cell.toml"
    # base: 0 deg found at 1500 + 2 * 20 = 1540 us; +45 deg at the guess (1540 + 500) - 40
    # = 2000 us -> gain 460 / 45 = 10.222 us/deg, sign +1. shoulder: skipped.
    # elbow: 0 deg at 1500 - 3 * 2 = 1494 (fine steps), -45 deg (forearm up) at the guess 994.
    # wrist: accepted as guessed (1500, 2000).
    # (a line of keys, then an empty line = Enter: record)
    keys = "++\n\n--\n\ns\nfff---\n\n\n\n\n"
    result = runner.invoke(
        hardware_app, ["calibrate", "--port", board.path, "--cell", str(cell)], input=keys
    )
    assert result.exit_code == 0, result.output
    assert "does not exist: starting from the default cell" in _text(result)
    cfg = load_cell_config(cell)
    base = cfg.servos["base"]
    assert base.centre_us == 1540 and base.sign == 1
    assert base.us_per_deg == pytest.approx(460 / 45)
    assert cfg.servos["shoulder"].us_per_deg == pytest.approx(2000 / 180)  # kept
    assert cfg.servos["elbow"].centre_us == 1494
    assert cfg.servos["wrist"].us_per_deg == pytest.approx(500 / 45)


def test_calibrate_quit_leaves_cell_untouched(hardware_app, board, tmp_path: Path) -> None:
    cell = tmp_path / "cell.toml"
    result = runner.invoke(
        hardware_app, ["calibrate", "--port", board.path, "--cell", str(cell)], input="+q\n"
    )
    assert result.exit_code == 1
    assert "calibration abandoned" in _text(result)
    assert not cell.exists()
    assert eventually(lambda: board.stops[-5:] == [0, 1, 2, 3, 4])


def test_jog_teacher_is_a_teacher(board) -> None:
    from rich.console import Console

    from empirobot.robot.interfaces import Teacher
    from empirobot.robot.ssc32 import SSC32Arm

    con = Console(file=open(os.devnull, "w"), width=100)  # noqa: SIM115
    with SSC32Arm(port=board.path, home_seconds=0.1) as arm:
        arm.home()
        keys = iter("1--\x00a2+\x00\n3+q")
        teacher = jog.JogTeacher(arm, keys, con)
        assert isinstance(teacher, Teacher)
        np.testing.assert_allclose(teacher.grasp_joints("A"), [80.0, -10.0, -20.0, 0.0])
        np.testing.assert_allclose(teacher.place_joints("B"), [80.0, -5.0, -20.0, 0.0])
        with pytest.raises(jog.TeachingAbandoned, match="show the grasp of A"):
            teacher.grasp_joints("A")
    con.file.close()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["teach", "--arm", "ur5"], "--arm ur5: arm kind must be one of"),
        (["teach", "--arm", "ssc32"], "needs --port"),
        (["teach", "--arm", "ssc32", "--port", "x", "--baud", "1234"], "baud must be one of"),
        (["teach", "--camera", "no/such/folder"], "no such folder or video file"),
        (["teach", "--cell", "missing.toml"], "missing.toml: no such file"),
    ],
)
def test_bad_options_are_one_line_errors(hardware_app, args, message) -> None:
    result = runner.invoke(hardware_app, args, input="q\n")
    assert result.exit_code == 1
    assert message in _text(result)
    assert "Traceback" not in result.output


def test_calibrate_all_skipped_writes_nothing(hardware_app, board, tmp_path: Path) -> None:
    cell = tmp_path / "cell.toml"
    args = ["calibrate", "--port", board.path, "--cell", str(cell)]
    result = runner.invoke(hardware_app, args, input="s\n" * 4)
    assert result.exit_code == 0, result.output
    assert "every joint was skipped" in _text(result) and "wrote" not in result.output
    assert not cell.exists()


@pytest.mark.parametrize("answer", ["y", "n"])
def test_calibrate_checks_home_and_limits(hardware_app, board, tmp_path: Path, answer) -> None:
    """Issue 15's trap: a calibrated base gain of 12.44 us/deg puts home (90 deg) at 2660 us;
    calibrate says what to change and, with y, changes it (keeping the file's comments)."""
    from empirobot.config import default_cell_config, save_cell_config
    from empirobot.robot.ssc32 import SSC32Arm

    cell = tmp_path / "cell.toml"
    save_cell_config(cell, default_cell_config())
    cell.write_text("# my arm\n" + cell.read_text())
    # base: 0 deg at 1540 us, +45 deg at 2040 + 60 = 2100 us -> 560 / 45 = 12.44 us/deg
    keys = "++\n\n+++\n\n" + "s\n" * 3 + answer + "\n"
    args = ["calibrate", "--port", board.path, "--cell", str(cell)]
    result = runner.invoke(hardware_app, args, input=keys)
    assert result.exit_code == 0, result.output
    text = _text(result)
    assert "base: home_deg 90 deg needs 2660 us under the new calibration" in text
    assert "set [arm] home_deg (base) to 77.1" in text
    assert "set [arm] limits_deg (base) to [-83.5, 77.1]" in text
    cfg = load_cell_config(cell)
    assert cfg.servos["base"].us_per_deg == pytest.approx(560 / 45)
    assert cell.read_text().startswith("# my arm\n")
    if answer == "y":
        assert cfg.arm.home_deg[0] == pytest.approx(77.1)
        assert cfg.arm.limits_deg[0] == pytest.approx((-83.5, 77.1))
        with SSC32Arm(cfg, port=board.path, home_seconds=0.1) as arm:
            arm.home()  # teach's first move now works
    else:
        assert cfg.arm.home_deg[0] == 90.0
        assert "change home and the limits" in text


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["teach", "--seed", "-3"], "--seed"),
        (["run", "--seed", "-3"], "--seed"),
        (["run", "--episodes", str(10**12)], "--episodes"),
        (["run", "--teach", "-1"], "--teach"),
        (["twin", "--seed", "-3"], "--seed"),
        (["twin", "--time-scale", "nan"], "must be a finite number"),
        (["calibrate", "--port", "x", "--jog-range", "2100,900"], "--jog-range"),
    ],
)
def test_bad_numbers_are_refused_in_one_line(hardware_app, args, message) -> None:
    result = runner.invoke(hardware_app, args, input="q\n")
    assert result.exit_code in (1, 2), result.output
    assert message in _text(result)
    assert result.exception is None or isinstance(result.exception, SystemExit)
