"""The twin: the fake SSC-32's servo outputs drive the simulated cell, an HTTP camera sees it;
the unchanged commands run on it through a real pty, a scripted person at the keys."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from empirobot.backends import make_camera
from empirobot.config import ArmGeometry, default_cell_config, load_cell_config, save_cell_config
from empirobot.robot.webcam import CameraError, SnapshotCamera

pytest.importorskip("serial")

from empirobot.hardware.rehearsal import rehearse
from empirobot.hardware.twin import Twin
from empirobot.robot.ssc32 import SSC32Arm
from empirobot.taught import read_taught_csv

runner = CliRunner()


def test_board_pulses_drive_the_cell_and_the_camera_sees_it() -> None:
    with Twin(time_scale=0.02, seed=3) as twin:
        camera = make_camera(twin.camera)
        assert isinstance(camera, SnapshotCamera)
        with SSC32Arm(port=twin.port) as arm:
            arm.home()
            home = twin.cell.truth.q_true
            before = camera.capture()
            q = arm.joints()
            q[0] -= 40.0  # the base turns the arm into the camera's view
            arm.move(q, seconds=0.5)
            after = camera.capture()  # a fresh frame: the arm has moved in it
            moved = twin.cell.truth.q_true
            arm.grip(True)
            assert twin.cell.arm.gripper_closed
        # the cell's true base angle followed the pulses, through its hidden servo model
        assert moved[0] == pytest.approx(home[0] - 40.0, abs=0.2 + 1.0 * 3)
        assert np.abs(moved - twin.cell.truth.true_joints(q)).max() < 0.2
        assert before.shape == (480, 640, 3)
        assert np.abs(after.astype(int) - before.astype(int)).mean() > 0.5
        report = twin.report()
    assert report.out_of_limits == 0 and report.frames == 2 and report.moves >= 3


def test_twin_counts_commands_outside_the_limits() -> None:
    cfg = default_cell_config()
    cfg = replace(cfg, arm=replace(cfg.arm, limits_deg=((-30.0, 90.0), *cfg.arm.limits_deg[1:])))
    with Twin(cfg, time_scale=0.02) as twin:
        import serial

        with serial.Serial(twin.port, 9600, timeout=0.5) as port:
            port.write(b"#0P1500#1P1500#2P1500#3P1500T100\r")  # all within the limits
            port.write(b"#0P611T100\r")  # base -80 deg: beyond [-30, 90] + 4 deg
            port.write(b"#4P2400\r")  # the gripper beyond open..closed
            port.write(b"Q\r")
            assert port.read(1) in (b".", b"+")
        report = twin.report()
    assert report.out_of_limits == 2
    assert "base -80.0 deg is beyond its limits [-30, 90]" in report.examples[0]
    assert "gripper 2400 us" in report.examples[1]


def test_snapshot_camera_errors_name_the_url(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="URL of an image"):
        SnapshotCamera("http://127.0.0.1:1/stream")
    with pytest.raises(ValueError, match="timeout_s"):
        SnapshotCamera("http://127.0.0.1:1/a.png", timeout_s=float("nan"))
    with pytest.raises(CameraError, match=r"camera http://127.0.0.1:1/a.png: no frame"):
        SnapshotCamera("http://127.0.0.1:1/a.png", timeout_s=1).capture()
    with Twin() as twin:
        url = twin.camera.replace("frame.png", "nothing.png")
        with pytest.raises(CameraError, match="no frame"):
            SnapshotCamera(url).capture()


def test_calibrate_on_the_twin_stays_within_tight_limits(hardware_app, tmp_path: Path) -> None:
    """Issue 12's breach: with base limits [-30, 30] calibrate jogged the base to +45 deg
    before any key and on to 90 deg. Every jog must now stay within the limits."""
    cell = tmp_path / "cell.toml"
    cfg = default_cell_config()
    lim = ((-30.0, 30.0), *cfg.arm.limits_deg[1:])
    cfg = replace(cfg, arm=ArmGeometry(limits_deg=lim, home_deg=(0.0, -10.0, -20.0, 0.0)))
    save_cell_config(cell, cfg)
    text = cell.read_text()
    cell.write_text(text.replace("[servos.base]", "# my base servo, a HS-485\n[servos.base]"))
    # 0 deg: Enter at once; the reference (+30 deg, the limit allows no more): 40 presses of
    # + try to go far beyond it, then Enter; the other joints skipped
    keys = "\n" + "+" * 40 + "\n\n" + "s\n" * 3
    with Twin(cfg, time_scale=0.02) as twin:
        result = runner.invoke(
            hardware_app, ["calibrate", "--port", twin.port, "--cell", str(cell)], input=keys
        )
        report = twin.report()
    assert result.exit_code == 0, result.output
    assert "now jog until base is at +30 deg" in result.output
    assert "not moved" in result.output
    assert report.out_of_limits == 0, report.examples
    assert report.moves >= 4  # home (2: gripper, joints), 0 deg, +30 deg, home
    written = cell.read_text()
    assert "# my base servo, a HS-485" in written  # comments kept
    base = load_cell_config(cell).servos["base"]
    assert base.centre_us == 1500 and base.sign == 1
    assert base.us_per_deg * 30 == pytest.approx(1833 - 1500, abs=1)  # the window's edge


def test_rehearsal_on_the_twin(tmp_path: Path) -> None:
    """doctor, a calibration of one joint, teach 2 scenes, run --teacher: 3 scenes taught,
    3 episodes, on the hobby cell; all through the pty and the camera URL, keys typed by a
    scripted person (the board's moves 50 times faster than real time)."""
    with Twin(time_scale=0.02, seed=0) as twin:
        result = rehearse(
            twin, tmp_path, calibrate=("base",), teach_examples=2, teach_scenes=3, episodes=3
        )
    text = "\n".join(line for lines in result.transcripts.values() for line in lines)
    assert "Traceback" not in text and "error:" not in text
    assert result.doctor_status == 0
    (base,) = result.calibration  # commanded to 0 deg, the base goes within 1 deg of it
    assert base.centre_error_deg < 1.0 < base.nominal_centre_error_deg  # (1.69 uncalibrated)
    # teach wrote 2 rows of the one taught-pose CSV, the marker seen at every pose
    assert result.taught_rows == 2 and result.taught_markers == (2, 2)
    (first, second) = read_taught_csv(tmp_path / "taught.csv")
    assert first.scene.startswith("arm:ssc32:") and first.scene != second.scene
    assert np.linalg.norm(first.xa[:2] - second.xa[:2]) > 1.0  # two scenes, two looks
    assert result.run_status == 0 and result.episodes == 3
    assert result.run_summary.endswith(f"in {tmp_path / 'data'}")
    assert result.report.out_of_limits == 0, result.report.examples
    taught = [s for s in result.report.scenes if s.label.startswith("teaching scene")]
    # the person's poses reach A (the robot then carries them out itself, arriving from
    # other directions through the hobby servos' backlash and deadband: not always a grasp)
    assert len(taught) == 3 and any(s.grasped for s in taught)
    assert (tmp_path / "data" / "models" / "robot.npz").exists()


def _narrow():
    cfg = default_cell_config()
    lim = ((-60.0, 60.0), (-30.0, 60.0), (-60.0, 60.0), (-60.0, 80.0))
    return replace(cfg, arm=replace(cfg.arm, limits_deg=lim, home_deg=(0.0, -10.0, -20.0, 0.0)))


@pytest.fixture(scope="module")
def narrow_twin():
    with Twin(_narrow(), time_scale=0.01) as twin:
        yield twin


def test_random_keys_never_breach_the_limits(hardware_app, narrow_twin, tmp_path_factory) -> None:
    """Whatever a person presses in teach and calibrate (hypothesis draws the keys), the
    board is never told a move outside cell.toml's limits and nothing ends in a traceback."""
    from hypothesis import HealthCheck, example, given, settings
    from hypothesis import strategies as st

    folder = tmp_path_factory.mktemp("keys")
    cell = folder / "cell.toml"
    save_cell_config(cell, _narrow())
    twin = narrow_twin
    # runs of one key on one joint (a person leaning on +), between other keys
    run = st.tuples(st.sampled_from("1234"), st.sampled_from("+-"), st.integers(0, 25))
    other = st.text(alphabet="fcvgabh<>x\n", max_size=3)
    teach_keys = st.lists(st.tuples(run, other), max_size=4).map(
        lambda rs: "".join(f"{j}c{k * n}{o}" for (j, k, n), o in rs)
    )
    cal_run = st.tuples(
        st.sampled_from("+-"), st.integers(0, 50), st.sampled_from(["", "\n", "f", "s"])
    )
    cal_keys = st.lists(cal_run, max_size=5).map(lambda rs: "".join(k * n + e for k, n, e in rs))

    @settings(max_examples=4, deadline=None, suppress_health_check=list(HealthCheck))
    @example(teach="1c" + "-" * 15 + "4c" + "+" * 20, cal="+" * 40)  # beyond base and wrist
    @given(teach=teach_keys, cal=cal_keys)
    def check(teach: str, cal: str) -> None:
        out = folder / "taught.csv"
        out.unlink(missing_ok=True)
        args = ["teach", "--arm", "ssc32", "--port", twin.port, "--camera", twin.camera]
        args += ["--cell", str(cell), "--out", str(out)]
        result = runner.invoke(hardware_app, args, input=teach + "\nq\n")
        assert result.exit_code in (0, 1), result.output
        assert result.exception is None or isinstance(result.exception, SystemExit)
        work = folder / "cal.toml"
        work.write_bytes(cell.read_bytes())
        args = ["calibrate", "--port", twin.port, "--cell", str(work)]
        result = runner.invoke(hardware_app, args, input=cal + "\nq\n")
        assert result.exit_code in (0, 1), result.output
        assert result.exception is None or isinstance(result.exception, SystemExit)
        report = twin.report()
        assert report.out_of_limits == 0, report.examples

    check()
    assert twin.report().moves > 20


def test_the_twin_moves_the_cell_as_the_bare_simulator_does() -> None:
    """Fidelity: the same commands through SSC32Arm, the pty and the twin reach the same
    true joints (hobby servos: backlash, deadband, sag) and the same grasp as SimArm."""
    from empirobot.config import CellConfig
    from empirobot.sim.cell import SimCell

    cfg = CellConfig.for_profile("hobby")

    def run(arm, cell) -> list:
        seen = []
        arm.home()
        qa = cell.teacher.grasp_joints("A")
        up = qa.copy()
        up[1] -= 10.0
        for step in (lambda: arm.move(up), lambda: arm.move(qa), lambda: arm.grip(True),
                     lambda: arm.move(up), lambda: arm.grip(False)):  # fmt: skip
            step()
            seen.append((cell.truth.q_true, cell.truth.holding))
        return seen

    bare = SimCell(cfg, seed=1)
    bare.reset(123)
    expected = run(bare.arm, bare)
    with Twin(cfg, seed=1, time_scale=0.02) as twin:
        twin.lay_out("fidelity", seed=123)
        with SSC32Arm(cfg, port=twin.port) as arm:
            got = run(arm, twin.cell)
    assert [h for _, h in got] == [h for _, h in expected] == [False, False, True, True, False]
    for (q, _), (q0, _) in zip(got, expected, strict=True):
        np.testing.assert_allclose(q, q0, atol=1e-9)
