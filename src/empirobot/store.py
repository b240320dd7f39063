"""The experience store: every taught example, every episode and the memory of
reliabilities, in SQLite (stdlib sqlite3, WAL mode, one transaction per write).

A run killed at any moment loses at most the episode in flight: an episode row and the
memory entries it changed are written in one transaction, so the database always holds a
consistent state, and the robot resumes from it (`load_memory`).

Tables (schema version 1):

- ``meta(key, value)``: ``schema_version`` and free settings.
- ``taught(id, t, part, features, pattern_hash, q_deg)``: examples shown by the teacher.
- ``episodes(id, t, mode, features_a, features_b, grasp_q, grasp_source, grasp_ok, place_q,
  place_source, place_ok, success, r_grasp, r_place, servo_steps, note)``.
- ``outputs(idx, part, features, q_deg, source, reliability, n_ok, n_fail)``: the memory's
  entries, ``idx`` being the entry's index in `ReliabilityMemory`.

Vectors are stored as JSON lists (features in pixels and degrees, joints in degrees).
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from empirobot.control.empirical import ReliabilityMemory
from empirobot.errors import EmpirobotError

SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS taught (
    id INTEGER PRIMARY KEY, t REAL NOT NULL, part TEXT NOT NULL, features TEXT NOT NULL,
    pattern_hash TEXT, q_deg TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS episodes (
    id INTEGER PRIMARY KEY, t REAL NOT NULL, mode TEXT NOT NULL,
    features_a TEXT, features_b TEXT, pattern_hash_a TEXT, pattern_hash_b TEXT,
    grasp_q TEXT, grasp_source TEXT, grasp_ok INTEGER,
    place_q TEXT, place_source TEXT, place_ok INTEGER,
    success INTEGER NOT NULL, r_grasp REAL, r_place REAL, servo_steps INTEGER, note TEXT);
CREATE TABLE IF NOT EXISTS outputs (
    idx INTEGER PRIMARY KEY, part TEXT NOT NULL, features TEXT NOT NULL, q_deg TEXT NOT NULL,
    source TEXT NOT NULL, reliability REAL NOT NULL CHECK (reliability BETWEEN 0 AND 1),
    n_ok INTEGER NOT NULL, n_fail INTEGER NOT NULL);
"""

EPISODE_FIELDS = (
    "mode",
    "features_a",
    "features_b",
    "pattern_hash_a",
    "pattern_hash_b",
    "grasp_q",
    "grasp_source",
    "grasp_ok",
    "place_q",
    "place_source",
    "place_ok",
    "success",
    "r_grasp",
    "r_place",
    "servo_steps",
    "note",
)


def _vec(v: Any) -> str | None:
    if v is None:
        return None
    return json.dumps([float(a) for a in np.asarray(v, dtype=float).ravel()])


def _unvec(s: str | None) -> np.ndarray | None:
    return None if s is None else np.asarray(json.loads(s), dtype=float)


def pattern_hash(pattern: np.ndarray) -> str:
    """A short stable hash (16 hex digits of SHA-256) of a binary pattern's bits."""
    import hashlib

    bits = np.packbits(np.asarray(pattern, dtype=bool).ravel())
    return hashlib.sha256(bits.tobytes()).hexdigest()[:16]


class ExperienceStore:
    """An experience database at ``path`` (created when missing). Use as a context manager
    or call `close`; the constructor only opens the file."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._db = sqlite3.connect(self.path, isolation_level=None, timeout=10.0)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
        except sqlite3.DatabaseError as exc:
            raise EmpirobotError(f"{self.path}: not an experience database ({exc})") from exc
        self._init_schema()

    def _init_schema(self) -> None:
        try:
            self._db.executescript(_SCHEMA)
            row = self._db.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
            if row is None:
                self._db.execute(
                    "INSERT INTO meta(key, value) VALUES ('schema_version', ?)",
                    (str(SCHEMA_VERSION),),
                )
            elif int(row[0]) != SCHEMA_VERSION:
                raise EmpirobotError(
                    f"{self.path}: experience schema version {row[0]}, this empirobot reads"
                    f" {SCHEMA_VERSION}"
                )
        except sqlite3.DatabaseError as exc:
            raise EmpirobotError(f"{self.path}: not an experience database ({exc})") from exc

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def close(self) -> None:
        """Close the database; safe to call twice."""
        if getattr(self, "_db", None) is not None:
            self._db.close()
            self._db = None  # type: ignore[assignment]

    def __enter__(self) -> ExperienceStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- meta -------------------------------------------------------------------------
    def set_meta(self, key: str, value: Any) -> None:
        """Store a JSON-serialisable setting."""
        with self._tx() as db:
            db.execute(
                "INSERT INTO meta(key, value) VALUES (?, ?) "
                "ON CONFLICT(key) DO UPDATE SET value=excluded.value",
                (key, json.dumps(value)),
            )

    def get_meta(self, key: str, default: Any = None) -> Any:
        """A setting stored with `set_meta`, or ``default``."""
        row = self._db.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
        return default if row is None else json.loads(row[0])

    # -- taught examples --------------------------------------------------------------
    def add_taught(
        self,
        part: str,
        features: np.ndarray,
        q_deg: np.ndarray,
        pattern_hash: str | None = None,
    ) -> int:
        """Record one taught example (features in px/deg, joints in degrees); returns its id."""
        with self._tx() as db:
            cur = db.execute(
                "INSERT INTO taught(t, part, features, pattern_hash, q_deg) VALUES (?,?,?,?,?)",
                (time.time(), part, _vec(features), pattern_hash, _vec(q_deg)),
            )
        return int(cur.lastrowid)

    def taught(self, part: str) -> tuple[np.ndarray, np.ndarray]:
        """All taught examples of ``part`` as (features (n, k), joints (n, 4))."""
        rows = self._db.execute(
            "SELECT features, q_deg FROM taught WHERE part=? ORDER BY id", (part,)
        ).fetchall()
        if not rows:
            return np.zeros((0, 0)), np.zeros((0, 4))
        return (
            np.stack([_unvec(f) for f, _ in rows]),
            np.stack([_unvec(q) for _, q in rows]),
        )

    # -- episodes and memory ----------------------------------------------------------
    def record_episode(
        self, episode: dict[str, Any], memory: ReliabilityMemory, changed: Iterable[int]
    ) -> int:
        """Write one episode row and the memory entries it changed, in one transaction."""
        unknown = set(episode) - set(EPISODE_FIELDS)
        if unknown:
            raise ValueError(f"unknown episode fields {sorted(unknown)}")
        row = {k: episode.get(k) for k in EPISODE_FIELDS}
        for k in ("features_a", "features_b", "grasp_q", "place_q"):
            row[k] = _vec(row[k])
        for k in ("grasp_ok", "place_ok", "success"):
            row[k] = None if row[k] is None else int(bool(row[k]))
        row["success"] = row["success"] or 0
        cols = ", ".join(("t", *EPISODE_FIELDS))
        marks = ", ".join("?" * (len(EPISODE_FIELDS) + 1))
        with self._tx() as db:
            cur = db.execute(
                f"INSERT INTO episodes({cols}) VALUES ({marks})",
                (time.time(), *(row[k] for k in EPISODE_FIELDS)),
            )
            self._write_entries(db, memory, changed)
        return int(cur.lastrowid)

    def save_memory(self, memory: ReliabilityMemory) -> None:
        """Write every entry of ``memory`` (one transaction)."""
        with self._tx() as db:
            self._write_entries(db, memory, range(len(memory)))

    @staticmethod
    def _write_entries(
        db: sqlite3.Connection, memory: ReliabilityMemory, changed: Iterable[int]
    ) -> None:
        for i in sorted(set(changed)):
            db.execute(
                "INSERT INTO outputs(idx, part, features, q_deg, source, reliability, n_ok,"
                " n_fail) VALUES (?,?,?,?,?,?,?,?) ON CONFLICT(idx) DO UPDATE SET"
                " reliability=excluded.reliability, n_ok=excluded.n_ok, n_fail=excluded.n_fail,"
                " q_deg=excluded.q_deg, features=excluded.features",
                (
                    i,
                    memory.parts[i],
                    _vec(memory.x[i]),
                    _vec(memory.q[i]),
                    memory.sources[i],
                    memory.r[i],
                    memory.n_ok[i],
                    memory.n_fail[i],
                ),
            )

    def load_memory(self, memory: ReliabilityMemory) -> int:
        """Restore the stored entries into an empty ``memory``; returns how many."""
        if len(memory):
            raise ValueError("load_memory needs an empty memory")
        rows = self._db.execute(
            "SELECT idx, part, features, q_deg, source, reliability, n_ok, n_fail FROM outputs"
            " ORDER BY idx"
        ).fetchall()
        for expect, (idx, part, f, q, src, r, ok, fail) in enumerate(rows):
            if idx != expect:
                raise EmpirobotError(f"{self.path}: memory entry {expect} is missing")
            memory.restore(part, _unvec(f), _unvec(q), src, r, ok, fail)
        return len(rows)

    def episodes(self) -> list[dict[str, Any]]:
        """All episodes, oldest first, as dicts (vectors as numpy arrays)."""
        cur = self._db.execute(f"SELECT id, t, {', '.join(EPISODE_FIELDS)} FROM episodes")
        names = [d[0] for d in cur.description]
        out = []
        for values in cur.fetchall():
            row = dict(zip(names, values, strict=True))
            for k in ("features_a", "features_b", "grasp_q", "place_q"):
                row[k] = _unvec(row[k])
            out.append(row)
        return out

    def count(self, table: str) -> int:
        """Number of rows in ``taught``, ``episodes`` or ``outputs``."""
        if table not in ("taught", "episodes", "outputs"):
            raise ValueError(f"no table {table!r}")
        return int(self._db.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0])
