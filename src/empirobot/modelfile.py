"""Model files: numpy arrays in a `.npz` plus a JSON header, never pickle.

The header records the format name and version, the model's parameters and a SHA-256
checksum over the arrays, so a damaged or foreign file fails with a clear message. Files are
written to a temporary file in the same folder, flushed, then renamed over the target, so a
crash never leaves half a model.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.errors import ModelFileError

HEADER_KEY = "__header__"


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write `data` to `path` through a temporary file and a rename (atomic on POSIX)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 `text` to `path` atomically (see `atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def save_model(
    path: str | os.PathLike[str],
    kind: str,
    version: int,
    params: dict[str, Any],
    arrays: dict[str, np.ndarray],
) -> Path:
    """Save `arrays` and a JSON header {kind, version, params, checksum} to `path` atomically.

    `params` must be JSON-serialisable. Returns the path written.
    """
    if HEADER_KEY in arrays:
        raise ValueError(f"array name {HEADER_KEY!r} is reserved")
    header = {
        "format": "empirobot-model",
        "kind": kind,
        "version": int(version),
        "params": params,
        "checksum": _checksum(arrays),
    }
    buf = io.BytesIO()
    payload = {name: np.asarray(a) for name, a in arrays.items()}
    payload[HEADER_KEY] = np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8)
    np.savez_compressed(buf, **payload)
    return atomic_write_bytes(path, buf.getvalue())


def load_model(
    path: str | os.PathLike[str], kind: str, version: int
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Load a file written by `save_model`; returns (params, arrays).

    Raises ModelFileError naming the file when it is missing, not an empirobot model, of
    another kind or version, or when its checksum does not match.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such model file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            if HEADER_KEY not in npz.files:
                raise ModelFileError(f"{path}: not an empirobot model file (no header)")
            header = json.loads(npz[HEADER_KEY].tobytes().decode("utf-8"))
            arrays = {name: npz[name] for name in npz.files if name != HEADER_KEY}
    except ModelFileError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as exc:
        raise ModelFileError(f"{path}: not a readable model file ({exc})") from exc
    if header.get("format") != "empirobot-model":
        raise ModelFileError(f"{path}: not an empirobot model file")
    if header.get("kind") != kind:
        raise ModelFileError(f"{path}: holds a {header.get('kind')!r} model, expected {kind!r}")
    if header.get("version") != version:
        raise ModelFileError(
            f"{path}: {kind} format version {header.get('version')}, this empirobot reads {version}"
        )
    if header.get("checksum") != _checksum(arrays):
        raise ModelFileError(f"{path}: checksum mismatch, the file is damaged")
    return header["params"], arrays
