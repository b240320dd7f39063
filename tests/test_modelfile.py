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
