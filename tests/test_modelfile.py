"""Model files: round trip, atomic write, clear errors for foreign or damaged files."""

from pathlib import Path

import numpy as np
import pytest

from empirobot.errors import ModelFileError
from empirobot.modelfile import load_model, save_model


def test_round_trip(tmp_path: Path) -> None:
    arrays = {"w": np.arange(12.0).reshape(3, 4), "t": np.array([True, False])}
    path = save_model(tmp_path / "m.npz", "toy", 1, {"a": 1.5}, arrays)
    params, back = load_model(path, "toy", 1)
    assert params == {"a": 1.5}
    np.testing.assert_array_equal(back["w"], arrays["w"])
    np.testing.assert_array_equal(back["t"], arrays["t"])
    assert [p.name for p in tmp_path.iterdir()] == ["m.npz"]  # no temporary file left


def test_wrong_kind_and_version(tmp_path: Path) -> None:
    path = save_model(tmp_path / "m.npz", "toy", 1, {}, {"w": np.zeros(2)})
    with pytest.raises(ModelFileError, match="expected 'other'"):
        load_model(path, "other", 1)
    with pytest.raises(ModelFileError, match="version 1"):
        load_model(path, "toy", 2)


def test_damaged_and_foreign(tmp_path: Path) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match=r"bad\.npz"):
        load_model(bad, "toy", 1)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, w=np.zeros(3))
    with pytest.raises(ModelFileError, match="no header"):
        load_model(foreign, "toy", 1)
    with pytest.raises(ModelFileError, match="no such"):
        load_model(tmp_path / "missing.npz", "toy", 1)


def test_checksum_detects_changed_array(tmp_path: Path) -> None:
    path = save_model(tmp_path / "m.npz", "toy", 1, {}, {"w": np.zeros(3)})
    with np.load(path) as npz:
        data = {k: npz[k] for k in npz.files}
    data["w"] = np.ones(3)
    np.savez(path, **data)
    with pytest.raises(ModelFileError, match="checksum"):
        load_model(path, "toy", 1)


def test_written_files_get_the_usual_permissions(tmp_path: Path) -> None:
    import os
    import stat

    from empirobot.modelfile import atomic_write_text

    path = atomic_write_text(tmp_path / "r.html", "<p>hi</p>")
    mask = os.umask(0o022)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask


# ----------------------------------------------------------------------------- hostile files


def _rewrite(path: Path, header: object, arrays: dict[str, np.ndarray]) -> None:
    import json

    payload = dict(arrays)
    payload["__header__"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(path, **payload)


def test_foreign_headers_and_raw_arrays(tmp_path: Path) -> None:
    from empirobot.modelfile import _checksum

    w = {"w": np.zeros(3)}
    good = {"format": "empirobot-model", "kind": "toy", "version": 1, "checksum": _checksum(w)}
    cases = {
        "list.npz": ([1, 2], "header is foreign"),
        "noparams.npz": (good, "no valid 'params'"),
        "strparams.npz": ({**good, "params": "x"}, "no valid 'params'"),
        "boolversion.npz": ({**good, "params": {}, "version": True}, "no valid 'version'"),
    }
    for name, (header, message) in cases.items():
        _rewrite(tmp_path / name, header, w)
        with pytest.raises(ModelFileError, match=message):
            load_model(tmp_path / name, "toy", 1)
    np.save(tmp_path / "raw.npy", np.zeros(4))
    with pytest.raises(ModelFileError, match=r"single numpy array \(\.npy\)"):
        load_model(tmp_path / "raw.npy", "toy", 1)
    (tmp_path / "rand.npz").write_bytes(np.random.default_rng(0).bytes(2000))
    with pytest.raises(ModelFileError, match=r"not an \.npz archive") as info:
        load_model(tmp_path / "rand.npz", "toy", 1)
    assert "pickle" not in str(info.value)
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(ModelFileError, match="empty file"):
        load_model(tmp_path / "empty.npz", "toy", 1)
    with pytest.raises(ModelFileError, match="is a folder"):
        load_model(tmp_path, "toy", 1)


def test_nan_weights_are_refused_but_not_in_the_loss_curve(tmp_path: Path) -> None:
    save_model(tmp_path / "a.npz", "toy", 1, {}, {"w": np.array([1.0, np.nan])})
    with pytest.raises(ModelFileError, match="'w' holds NaN"):
        load_model(tmp_path / "a.npz", "toy", 1)
    curve = {"w": np.ones(2), "loss_curve": np.array([1.0, np.inf])}
    save_model(tmp_path / "b.npz", "toy", 1, {}, curve)
    assert np.isinf(load_model(tmp_path / "b.npz", "toy", 1)[1]["loss_curve"][1])


def test_members_too_large_are_refused_before_reading(tmp_path: Path, monkeypatch) -> None:
    import zipfile

    from empirobot import modelfile

    save_model(tmp_path / "m.npz", "toy", 1, {}, {"w": np.zeros(300_000)})  # 2.4 MB, compressed
    assert (tmp_path / "m.npz").stat().st_size < 100_000
    monkeypatch.setattr(modelfile, "MAX_MEMBER_BYTES", 1_000_000)
    read = []
    real_read = zipfile.ZipExtFile.read
    monkeypatch.setattr(
        zipfile.ZipExtFile, "read", lambda self, n=-1: read.append(n) or real_read(self, n)
    )
    with pytest.raises(ModelFileError, match=r"'w' would take 2,400,128 bytes, above the limit"):
        load_model(tmp_path / "m.npz", "toy", 1)
    assert all(0 <= n <= 1 << 16 for n in read)  # no member was read whole


def test_an_array_header_that_lies_is_refused(tmp_path: Path) -> None:
    import io
    import zipfile

    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        head, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
    )
    with zipfile.ZipFile(tmp_path / "lie.npz", "w") as zf:
        zf.writestr("w.npy", b"\x93NUMPY" + head.getvalue()[6:] + b"\0" * 80)
    with pytest.raises(ModelFileError, match="claims 8,000,000,000,000 bytes"):
        load_model(tmp_path / "lie.npz", "toy", 1)


# ----------------------------------------------------------------------------- outputs


def test_atomic_write_creates_only_the_last_folder(tmp_path: Path) -> None:
    from empirobot.modelfile import OutputError, atomic_write_bytes

    atomic_write_bytes(tmp_path / "new" / "a.bin", b"x")
    assert (tmp_path / "new" / "a.bin").read_bytes() == b"x"
    with pytest.raises(OutputError, match="no such folder"):
        atomic_write_bytes(tmp_path / "x" / "y" / "a.bin", b"x")
    assert not (tmp_path / "x").exists()
    with pytest.raises(OutputError, match="is a folder"):
        atomic_write_bytes(tmp_path / "new", b"x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        atomic_write_bytes(tmp_path / "new" / "a.bin" / "b.bin", b"x")


def test_check_output_path_refuses_inputs_by_any_name(tmp_path: Path) -> None:
    import os

    from empirobot.modelfile import OutputError, check_output_path

    src = tmp_path / "in.csv"
    src.write_text("a\n")
    os.link(src, tmp_path / "hard.csv")
    (tmp_path / "soft.csv").symlink_to(src)
    for alias in ("in.csv", "hard.csv", "soft.csv", "./in.csv"):
        with pytest.raises(OutputError, match="outputs never replace an input"):
            check_output_path(tmp_path / alias, suffixes=(".csv",), inputs=(src,))
    with pytest.raises(OutputError, match=r"extension '\.CSVX'"):
        check_output_path(tmp_path / "o.CSVX", suffixes=(".csv",))
    assert check_output_path(tmp_path / "o.CSV", suffixes=(".csv",), inputs=(src, None))


def test_text_inputs_are_checked_before_they_are_read(tmp_path) -> None:
    import pytest

    from empirobot.config import ConfigError
    from empirobot.errors import EmpirobotError
    from empirobot.modelfile import read_text_input

    ok = tmp_path / "ok.csv"
    ok.write_bytes("\ufeffa,b\n1,2\n".encode())
    assert read_text_input(ok, "a CSV file") == "a,b\n1,2\n"  # the BOM dropped
    cases = {
        tmp_path: "is a folder, not a CSV file",
        tmp_path / "missing.csv": "no such file",
        ok: "above the limit of 4 for a CSV file",
    }
    for path, words in cases.items():
        with pytest.raises(EmpirobotError, match=words):
            read_text_input(path, "a CSV file", max_bytes=4 if path == ok else 10**6)
    for i, raw in enumerate((b"\xff\xfe\x81", b"a,b\n\x00\x01")):  # undecodable; NUL bytes
        bad = tmp_path / f"bad{i}.toml"
        bad.write_bytes(raw)
        with pytest.raises(ConfigError, match="not a text file"):
            read_text_input(bad, "a cell.toml", error=ConfigError)
