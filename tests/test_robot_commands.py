"""The demo, learn and report commands: bad input gives one line and a non-zero exit."""

from pathlib import Path

from typer.testing import CliRunner

from empirobot.cli import app

runner = CliRunner()


def test_data_folder_that_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "file.txt"
    f.write_text("x")
    for args in (["learn", "--data", str(f)], ["demo", "--out", str(f)]):
        result = runner.invoke(app, args)
        assert result.exit_code == 1
        assert "is a file, not a folder" in result.output


def test_report_of_an_empty_folder(tmp_path: Path) -> None:
    result = runner.invoke(app, ["report", "--data", str(tmp_path)])
    assert result.exit_code == 1
    assert "no experience.sqlite3" in result.output


def write_episodes(folder: Path, n: int) -> None:
    """An experience store with ``n`` episodes, every other one a failure."""
    import numpy as np

    from empirobot.control.empirical import ReliabilityMemory
    from empirobot.store import ExperienceStore

    with ExperienceStore(folder / "experience.sqlite3") as st:
        m = ReliabilityMemory(scales={"A": np.ones(3), "B": np.ones(2)})
        for k in range(n):
            i = m.add("A", np.full(3, float(k)), np.zeros(4), "servo")
            note = "" if k % 2 == 0 else "A is not on B"
            st.record_episode({"mode": "episode", "success": not note, "note": note}, m, [i])


def test_report_of_a_damaged_model(tmp_path: Path) -> None:
    write_episodes(tmp_path, 1)
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "parts.npz").write_bytes(b"garbage")
    result = runner.invoke(app, ["report", "--data", str(tmp_path)])
    assert result.exit_code == 1
    assert "parts.npz" in result.output


def test_report_writes_html(tmp_path: Path) -> None:
    write_episodes(tmp_path, 5)
    result = runner.invoke(app, ["report", "--data", str(tmp_path)])
    assert result.exit_code == 0, result.output
    html = (tmp_path / "experience-report.html").read_text()
    assert "Learning curve" in html and "A is not on B" in html and "<td>5</td>" in html


def test_demo_never_replaces_a_robots_experience(tmp_path: Path) -> None:
    from empirobot.store import ExperienceStore

    with ExperienceStore(tmp_path / "experience.sqlite3") as st:
        st.add_taught("A", [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 0.0])
    result = runner.invoke(app, ["demo", "--out", str(tmp_path), "--unseen", "1"])
    assert result.exit_code == 1
    assert "not a demo's" in result.output
    with ExperienceStore(tmp_path / "experience.sqlite3") as st:
        assert st.count("taught") == 1
