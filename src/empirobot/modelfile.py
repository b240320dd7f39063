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
import math
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.errors import EmpirobotError, ModelFileError

HEADER_KEY = "__header__"


MAX_TEXT_BYTES = 200 * 2**20
"""The largest text input read (a CSV of taught poses or features, a cell.toml is less)."""


def read_text_input(
    path: str | Path,
    what: str,
    max_bytes: int = MAX_TEXT_BYTES,
    error: type[EmpirobotError] = EmpirobotError,
) -> str:
    """The text of the input file ``path`` (UTF-8, a BOM allowed), or one ``error`` naming
    the file: a folder, missing, above ``max_bytes``, unreadable, or not text (undecodable,
    or holding NUL bytes). ``what`` names the kind of file in the message ("a CSV file")."""
    path = Path(path)
    if path.is_dir():
        raise error(f"{path}: is a folder, not {what}")
    if not path.is_file():
        raise error(f"{path}: no such file")
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise error(f"{path}: {size:,} bytes, above the limit of {max_bytes:,} for {what}")
        raw = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = "\x00"
    if "\x00" in text:
        raise error(f"{path}: not a text file ({what} is UTF-8 text)")
    return text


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


class OutputError(EmpirobotError):
    """An output path that cannot or must not be written (a folder, a missing folder, an
    input of the same command, an extension of another format)."""


def _check_parent(path: Path) -> None:
    """The folder ``path`` goes in must exist, or only its last level be missing."""
    parent = path.parent
    if parent.is_dir():
        return
    if parent.exists():
        raise OutputError(f"{path}: {parent} is a file, not a folder")
    if not parent.parent.is_dir():
        raise OutputError(
            f"{path}: no such folder {parent} (only a missing last folder is created)"
        )


def check_output_path(
    path: str | os.PathLike[str],
    *,
    suffixes: tuple[str, ...] | None = None,
    inputs: tuple[str | os.PathLike[str] | None, ...] = (),
    option: str = "output",
) -> Path:
    """Refuse an output path before any work is done: a folder, a missing folder (only a
    missing last level is created), an extension not in ``suffixes`` (the format follows
    the name), or one of the command's ``inputs`` (outputs never replace an input)."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a folder; give a file name")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        got = f"extension {path.suffix!r}" if path.suffix else "no extension"
        raise OutputError(f"{option} {path}: {got}; use {', '.join(suffixes)}")
    for given in inputs:
        if given is not None and _same_file(path, Path(given)):
            raise OutputError(
                f"{option} {path}: is the input {given}; outputs never replace an input,"
                " give another name"
            )
    _check_parent(path)
    return path


def _same_file(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write `data` to `path` through a temporary file and a rename (atomic on POSIX).

    The folder is created when only its last level is missing; a path that is a folder,
    or whose folder's parent is missing too, is refused (OutputError), and so is a failed
    write (full disk, read-only folder), with the path named and nothing half-written.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give a file name")
    _check_parent(path)
    try:
        path.parent.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({_describe(exc)})") from exc
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write ({_describe(exc)})") from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _describe(exc: OSError) -> str:
    import errno

    name = errno.errorcode.get(exc.errno or 0)
    text = exc.strerror or str(exc)
    return f"{text}, {name}" if name else text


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


MAX_MEMBER_BYTES = 256 * 2**20
"""Largest array a model file may hold, bytes (checked in the zip directory and each array's
header before anything is decompressed)."""
MAX_TOTAL_BYTES = 512 * 2**20
_NONFINITE_OK = frozenset({"loss_curve"})  # a learning curve's history, not weights


def _check_members(path: Path, zf: zipfile.ZipFile) -> None:
    """Refuse members too large, before reading them: the uncompressed size in the zip
    directory and the shape x item size in each array's .npy header."""
    total = 0
    for info in zf.infolist():
        name = info.filename.removesuffix(".npy")
        if info.file_size > MAX_MEMBER_BYTES:
            raise ModelFileError(
                f"{path}: array {name!r} would take {info.file_size:,} bytes, above the"
                f" limit of {MAX_MEMBER_BYTES:,}"
            )
        total += info.file_size
        if total > MAX_TOTAL_BYTES:
            raise ModelFileError(
                f"{path}: the arrays would take more than {MAX_TOTAL_BYTES:,} bytes in all"
            )
        with zf.open(info) as f:
            try:
                major, _minor = np.lib.format.read_magic(f)
                read = {
                    1: np.lib.format.read_array_header_1_0,
                    2: np.lib.format.read_array_header_2_0,
                }.get(major)
                if read is None:
                    raise ValueError(f"npy format version {major}")
                shape, _fortran, dtype = read(f)
            except ValueError as exc:
                raise ModelFileError(
                    f"{path}: array {name!r} is not a numpy array ({exc})"
                ) from None
        if dtype.hasobject:
            raise ModelFileError(f"{path}: array {name!r} holds Python objects; refused")
        nbytes = math.prod(shape) * dtype.itemsize
        if nbytes > info.file_size:
            raise ModelFileError(
                f"{path}: array {name!r} claims {nbytes:,} bytes but holds {info.file_size:,}"
                " (damaged)"
            )


def _read_archive(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(header, arrays) of an empirobot .npz, every check short of the model's kind."""
    if not path.exists():
        raise ModelFileError(f"{path}: no such model file")
    if not path.is_file():
        raise ModelFileError(f"{path}: is a folder, not a model file")
    try:
        with path.open("rb") as f:
            magic = f.read(6)
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if magic == b"\x93NUMPY":
        raise ModelFileError(f"{path}: a single numpy array (.npy), not an empirobot model (.npz)")
    if not magic:
        raise ModelFileError(f"{path}: empty file, not a model")
    if not zipfile.is_zipfile(path):
        raise ModelFileError(f"{path}: not an empirobot model file (not an .npz archive)")
    try:
        with zipfile.ZipFile(path) as zf:
            _check_members(path, zf)
        with np.load(path, allow_pickle=False) as npz:
            if HEADER_KEY not in npz.files:
                raise ModelFileError(f"{path}: not an empirobot model file (no header)")
            header = json.loads(npz[HEADER_KEY].tobytes().decode("utf-8"))
            arrays = {name: npz[name] for name in npz.files if name != HEADER_KEY}
    except ModelFileError:
        raise
    except (
        OSError,
        ValueError,
        zipfile.BadZipFile,
        json.JSONDecodeError,
        EOFError,
        UnicodeDecodeError,
        NotImplementedError,  # a zip compression numpy cannot read
    ) as exc:
        raise ModelFileError(f"{path}: not a readable model file ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != "empirobot-model":
        raise ModelFileError(f"{path}: not an empirobot model file (its header is foreign)")
    for key, tp in (("kind", str), ("version", int), ("params", dict), ("checksum", str)):
        if not isinstance(header.get(key), tp) or isinstance(header.get(key), bool):
            raise ModelFileError(f"{path}: damaged model header (no valid {key!r})")
    if header["checksum"] != _checksum(arrays):
        raise ModelFileError(f"{path}: checksum mismatch, the file is damaged")
    for name, a in arrays.items():
        if name not in _NONFINITE_OK and a.dtype.kind in "fc" and not np.isfinite(a).all():
            raise ModelFileError(f"{path}: array {name!r} holds NaN or infinite values")
    return header, arrays


def check_model_file(path: str | os.PathLike[str]) -> tuple[str, int]:
    """(kind, version) of a readable empirobot model file; ModelFileError says what is wrong."""
    header, _arrays = _read_archive(Path(path))
    return header["kind"], header["version"]


def load_model(
    path: str | os.PathLike[str], kind: str, version: int
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Load a file written by `save_model`; returns (params, arrays).

    Raises ModelFileError naming the file when it is missing, not an empirobot model (a raw
    .npy, random bytes, a header that is not a JSON object or has no params), of another
    kind or version, when an array would be too large (checked before decompressing), holds
    NaN or infinite values, or the checksum does not match.
    """
    path = Path(path)
    header, arrays = _read_archive(path)
    if header["kind"] != kind:
        raise ModelFileError(f"{path}: holds a {header['kind']!r} model, expected {kind!r}")
    if header["version"] != version:
        raise ModelFileError(
            f"{path}: {kind} format version {header['version']}, this empirobot reads {version}"
        )
    return header["params"], arrays
