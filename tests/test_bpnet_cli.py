"""`empirobot bpnet paper | train | predict` through the CLI, and the learning-curve PNG."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from empirobot.cli import app
from empirobot.nets.bpnet import BPNet
from empirobot.report.figures_bpnet import learning_curve_png

runner = CliRunner()


def _write_ik_csv(path: Path, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q1, q2 = rng.uniform(-60, 60, n), rng.uniform(17, 115, n)
    r1, r12 = np.radians(q1), np.radians(q1 + q2)
    X = np.c_[100 * np.cos(r1) + 80 * np.cos(r12), 100 * np.sin(r1) + 80 * np.sin(r12)]
    Y = np.c_[q1, q2]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["id", "kx", "ky", "th1", "th2"])
        for i, (x, y) in enumerate(zip(X, Y, strict=True)):
            w.writerow([i, *x, *y])
    return X, Y


def _max_error(output: str, who: str) -> float:
    m = re.search(rf"{who}:\s+max \|error\| (\S+) deg", output)
    assert m, output
    return float(m.group(1))


@pytest.mark.parametrize(("part", "optimizer"), [("A", "delta"), ("B", "lm")])
def test_paper_command_beats_the_paper(part: str, optimizer: str, tmp_path: Path) -> None:
    png = tmp_path / "curve.png"
    model = tmp_path / "m.npz"
    args = ["bpnet", "paper", "--part", part, "--optimizer", optimizer, "--plot", str(png)]
    result = runner.invoke(app, [*args, "--model", str(model)])
    assert result.exit_code == 0, result.output
    assert "Table 3" in result.output
    assert _max_error(result.output, "empirobot") <= 0.05  # the target
    assert _max_error(result.output, "paper") == (1.0 if part == "A" else 10.0)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert BPNet.load(model).layers == ((3 if part == "A" else 2), 10, 10, 4)


def test_paper_command_bad_part() -> None:
    result = runner.invoke(app, ["bpnet", "paper", "--part", "C"])
    assert result.exit_code == 1 and "--part must be A or B" in result.output


def test_train_then_predict(tmp_path: Path) -> None:
    data = tmp_path / "ik.csv"
    _, Y = _write_ik_csv(data, 80)
    model, png = tmp_path / "net.npz", tmp_path / "curve.png"
    result = runner.invoke(
        app,
        ["bpnet", "train", str(data), "--inputs", "kx,ky", "--outputs", "th1,th2",
         "--layers", "2,10,10,2", "--optimizer", "lm", "--epochs", "60",
         "--model", str(model), "--plot", str(png)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "60 epochs" in result.output and model.is_file() and png.is_file()
    out = tmp_path / "pred.csv"
    result = runner.invoke(app, ["bpnet", "predict", str(data), "--model", str(model),
                                 "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["kx", "ky", "th1", "th2"] and len(rows) == 81
    P = np.array(rows[1:], dtype=float)[:, 2:]
    assert np.abs(P - Y).max() < 2.0  # degrees, 60 LM iterations on 80 rows
    assert "max |error|" in result.output  # the file has th1, th2: error reported
    # stdout form
    result = runner.invoke(app, ["bpnet", "predict", str(data), "--model", str(model)])
    assert result.exit_code == 0 and result.output.startswith("kx,ky,th1,th2\n")


def test_train_delta_default_layers(tmp_path: Path) -> None:
    data = tmp_path / "ik.csv"
    _write_ik_csv(data, 30)
    args = ["bpnet", "train", str(data), "--inputs", "kx,ky", "--outputs", "th1,th2"]
    result = runner.invoke(app, [*args, "--epochs", "300", "--batch", "online"])
    assert result.exit_code == 0, result.output
    assert "2x10x10x2" in result.output and "300 epochs" in result.output


@pytest.mark.parametrize(
    ("content", "extra", "message"),
    [
        ("", [], "is empty"),
        ("kx,ky,th1,th2\n", [], "only a header"),
        ("kx,ky,th1\n1,2,3\n4,5,6\n", [], "no column 'th2'; the columns are kx, ky, th1"),
        ("kx,ky,th1,th2\n1,2,3,4\n1,abc,3,4\n", [], "line 3, column 'ky': 'abc' is not a number"),
        ("kx,ky,th1,th2\n1,2,3,4\n1,nan,3,4\n", [], "is not finite"),
        ("kx,ky,th1,th2\n1,2,3,4\n1,2\n", [], "line 3 has no value for column 'th1'"),
        ("kx,ky,th1,th2\n1,2,3,4\n5,6,7,8\n", ["--layers", "3,10,2"], "does not match the data"),
        ("kx,ky,th1,th2\n1,2,3,4\n5,6,7,8\n", ["--optimizer", "adam"], "optimizer must be"),
        ("kx,ky,th1,th2\n1,2,3,4\n", [], "at least 2"),
        ("kx,ky,th1,th2\n1,2,3,4\n5,6,7,8\n", ["--activation", "gelu"], "activation must be"),
        ("kx,ky,th1,th2\n1,2,3,4\n5,6,7,8\n", ["--batch", "x"], "--batch must be"),
    ],
)
def test_train_bad_files(tmp_path: Path, content: str, extra: list[str], message: str) -> None:
    data = tmp_path / "d.csv"
    data.write_text(content)
    args = ["bpnet", "train", str(data), "--inputs", "kx,ky", "--outputs", "th1,th2"]
    result = runner.invoke(app, [*args, "--epochs", "5", *extra])
    assert result.exit_code == 1, result.output
    assert message in result.output
    assert "Traceback" not in result.output


def test_train_divergence_reported(tmp_path: Path) -> None:
    data = tmp_path / "ik.csv"
    _write_ik_csv(data, 20)
    args = ["bpnet", "train", str(data), "--inputs", "kx,ky", "--outputs", "th1,th2"]
    result = runner.invoke(app, [*args, "--activation", "relu", "--lr", "50", "--epochs", "2000"])
    assert result.exit_code == 1
    assert "training diverged" in result.output and "lower learning_rate" in result.output


def test_missing_files(tmp_path: Path) -> None:
    result = runner.invoke(app, ["bpnet", "train", str(tmp_path / "no.csv")])
    assert result.exit_code == 1 and "no such file" in result.output
    data = tmp_path / "d.csv"
    data.write_text("kx,ky\n1,2\n")
    result = runner.invoke(app, ["bpnet", "predict", str(data), "--model", str(tmp_path / "m")])
    assert result.exit_code == 1 and "no such model file" in result.output


def test_learning_curve_png(tmp_path: Path) -> None:
    path = learning_curve_png({"a": [1.0, 0.1, 0.01], "b": [2.0, 0.0, np.nan]}, tmp_path / "c.png",
                              reference={"paper": 0.05})  # fmt: skip
    assert path.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ValueError):
        learning_curve_png({}, tmp_path / "d.png")
