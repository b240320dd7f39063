"""`empirobot identify`: tables, JSON, Fig. 2 pictures and bad files (CliRunner and one
real subprocess)."""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import sys
import zlib
from importlib.resources import files
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from empirobot.cli import app
from empirobot.vision.files import binary_paths

SAMPLE = Path(str(files("empirobot") / "data" / "sample_frame.png"))
runner = CliRunner()


def run(*args: str):
    return runner.invoke(app, ["identify", *args])


def test_table_for_the_sample_frame() -> None:
    result = run(str(SAMPLE))
    assert result.exit_code == 0, result.output
    assert f"{SAMPLE}: 640 x 480 px, threshold 128, 2 blobs" in result.stdout
    assert "Kx" in result.stdout and "theta" in result.stdout
    assert "30.0" in result.stdout  # the hammer's theta


def test_json_one_object_per_file(tmp_path: Path) -> None:
    other = tmp_path / "copy.png"
    shutil.copy(SAMPLE, other)
    result = run(str(SAMPLE), str(other), "--json", "--threshold", "auto")
    assert result.exit_code == 0
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 2
    records = [json.loads(line) for line in lines]
    assert records[0]["file"] == str(SAMPLE) and records[1]["file"] == str(other)
    assert records[0]["threshold"] == records[1]["threshold"] != 128
    blob = records[0]["blobs"][1]
    for key in ("area", "kx", "ky", "ix", "iy", "ixy", "theta_deg", "touches_border"):
        assert key in blob
    assert blob["theta_deg"] == pytest.approx(30.0, abs=0.5)
    assert records[0]["blobs"][0]["theta_deg"] is None  # the square frame: undefined


def test_bright_objects(tmp_path: Path) -> None:
    result = run(str(SAMPLE), "--json", "--object", "bright")
    assert result.exit_code == 0
    assert json.loads(result.stdout)["blobs"][0]["touches_border"] is True  # the table


def test_save_binary_one_image(tmp_path: Path) -> None:
    out = tmp_path / "fig2.png"
    result = run(str(SAMPLE), "--save-binary", str(out))
    assert result.exit_code == 0 and out.exists()
    pic = cv2.imread(str(out))
    assert pic.shape == (480, 640, 3)
    white = np.all(pic == 255, axis=-1).sum()
    assert 0.75 * (10920 + 4199) < white < 10920 + 4199  # the parts, less their outlines
    assert np.all(pic == (0, 200, 0), axis=-1).any()  # outlines drawn


def test_save_binary_several_images(tmp_path: Path) -> None:
    (tmp_path / "x").mkdir()
    a, b, c = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "x" / "a.png"
    for p in (a, b, c):
        shutil.copy(SAMPLE, p)
    out = tmp_path / "out" / "fig.png"
    result = run(str(a), str(b), str(c), "--save-binary", str(out))
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in out.parent.iterdir())
    assert names == ["fig-a-2.png", "fig-a.png", "fig-b.png"]
    assert binary_paths(out, [a]) == [out]


def test_bad_files_are_reported_and_skipped(tmp_path: Path) -> None:
    text = tmp_path / "notes.png"
    text.write_text("not a picture")
    cut = tmp_path / "cut.png"
    cut.write_bytes(SAMPLE.read_bytes()[:5000])
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    missing = tmp_path / "missing.png"
    result = run(str(missing), str(text), str(SAMPLE), str(cut), str(empty), "--json")
    assert result.exit_code == 1
    assert len(result.stdout.strip().splitlines()) == 1  # the good file still came out
    err = result.stderr
    assert f"{missing}: no such file" in err
    assert f"{text}: not an image" in err
    assert f"{cut}: truncated PNG" in err
    assert f"{empty}: empty file" in err
    assert "4 of 5 file(s) failed" in err
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_blank_frame_is_an_empty_result(tmp_path: Path) -> None:
    white = tmp_path / "white.png"
    cv2.imwrite(str(white), np.full((40, 50, 3), 255, np.uint8))
    black = tmp_path / "black.png"
    cv2.imwrite(str(black), np.zeros((40, 50, 3), np.uint8))
    result = run(str(white), str(black), "--json")
    assert result.exit_code == 0
    assert [json.loads(x)["blobs"] for x in result.stdout.splitlines()] == [[], []]
    table = run(str(white))
    assert table.exit_code == 0 and "no blobs" in table.stdout


def test_one_pixel_blob(tmp_path: Path) -> None:
    img = np.full((40, 50, 3), 255, np.uint8)
    img[20, 25] = 0
    path = tmp_path / "dot.png"
    cv2.imwrite(str(path), img)
    result = run(str(path), "--min-area", "1")
    assert result.exit_code == 0 and "undef" in result.stdout


@pytest.mark.parametrize("value", ["300", "-1", "otsu", "12.5"])
def test_bad_threshold_is_a_usage_error(value: str) -> None:
    result = run(str(SAMPLE), "--threshold", value)
    assert result.exit_code == 2
    assert "threshold" in result.output.lower() or "0..256" in result.output


def test_bad_object_side() -> None:
    assert run(str(SAMPLE), "--object", "grey").exit_code == 2


def test_unwritable_binary_output(tmp_path: Path) -> None:
    result = run(str(SAMPLE), "--save-binary", str(tmp_path / "fig.xyz"))
    assert result.exit_code == 1 and "fig.xyz" in result.stderr


def test_real_subprocess(tmp_path: Path) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    out = subprocess.run(
        [sys.executable, "-m", "empirobot", "identify", str(SAMPLE), str(bad), "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1
    record = json.loads(out.stdout)
    assert len(record["blobs"]) == 2
    assert str(bad) in out.stderr and "Traceback" not in out.stderr


def test_oversize_image_is_refused_by_name(tmp_path: Path) -> None:
    ihdr = struct.pack(">IIBBBBB", 20_000, 20_000, 8, 2, 0, 0, 0)  # 400 megapixels

    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = struct.pack(">I", zlib.crc32(kind + body))
        return struct.pack(">I", len(body)) + kind + body + crc

    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))
    result = run(str(bomb), str(SAMPLE), "--json")
    assert result.exit_code == 1
    assert f"{bomb}: image is 20000 x 20000" in result.stderr
    assert "above the limit of 50,000,000" in result.stderr
    assert len(result.stdout.strip().splitlines()) == 1


def test_file_names_with_brackets_are_printed_as_they_are(tmp_path: Path) -> None:
    odd = tmp_path / "frame[red].png"
    shutil.copy(SAMPLE, odd)
    missing = tmp_path / "no[bold]such.png"
    result = run(str(odd), str(missing))
    assert result.exit_code == 1
    assert f"{odd}: 640 x 480 px" in result.stdout
    assert f"{missing}: no such file" in result.stderr
