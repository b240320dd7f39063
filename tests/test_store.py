"""The experience store: round trips, transactions, resume, and a kill -9 mid-run."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from empirobot.control.empirical import ReliabilityMemory
from empirobot.errors import EmpirobotError
from empirobot.store import ExperienceStore, pattern_hash


def new_memory() -> ReliabilityMemory:
    return ReliabilityMemory(scales={"A": np.ones(3) * 10, "B": np.ones(2) * 10})


def test_taught_round_trip(tmp_path: Path) -> None:
    with ExperienceStore(tmp_path / "e.sqlite3") as st:
        st.add_taught("A", np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 3.0, 4.0]), "ab")
        st.add_taught("A", np.array([4.0, 5.0, 6.0]), np.array([5.0, 6.0, 7.0, 8.0]))
        X, Q = st.taught("A")
    assert X.shape == (2, 3) and Q.shape == (2, 4)
    np.testing.assert_array_equal(Q[1], [5, 6, 7, 8])


def test_episode_and_memory_resume(tmp_path: Path) -> None:
    path = tmp_path / "e.sqlite3"
    m = new_memory()
    x = np.array([1.0, 2.0, 3.0])
    i = m.add("A", x, np.ones(4), "servo")
    with ExperienceStore(path) as st:
        st.record_episode(
            {
                "mode": "autonomous",
                "features_a": x,
                "grasp_q": np.ones(4),
                "success": True,
                "grasp_source": "servo",
                "r_grasp": m.r[i],
            },
            m,
            [i],
        )
    m2 = new_memory()
    with ExperienceStore(path) as st:
        assert st.load_memory(m2) == 1
        eps = st.episodes()
    assert m2.r == m.r and m2.sources == ["servo"]
    assert eps[0]["success"] == 1 and eps[0]["grasp_source"] == "servo"
    np.testing.assert_array_equal(eps[0]["features_a"], x)


def test_failed_write_rolls_back(tmp_path: Path) -> None:
    m = new_memory()
    i = m.add("A", np.zeros(3), np.ones(4), "servo")
    m.r[i] = 2.0  # violates the CHECK constraint: the whole transaction must roll back
    with ExperienceStore(tmp_path / "e.sqlite3") as st:
        with pytest.raises(sqlite3.IntegrityError):
            st.record_episode({"mode": "x", "success": False}, m, [i])
        assert st.count("episodes") == 0 and st.count("outputs") == 0
        with pytest.raises(ValueError, match="unknown episode"):
            st.record_episode({"mode": "x", "success": False, "colour": 1}, m, [])


def test_not_a_database(tmp_path: Path) -> None:
    bad = tmp_path / "bad.sqlite3"
    bad.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(EmpirobotError, match=r"bad\.sqlite3"):
        ExperienceStore(bad)


def test_pattern_hash_is_stable() -> None:
    p = np.zeros((80, 80), dtype=bool)
    p[10:20, 10:30] = True
    assert pattern_hash(p) == pattern_hash(p.astype(np.uint8))
    q = p.copy()
    q[0, 0] = True
    assert pattern_hash(p) != pattern_hash(q)


WRITER = """
import sys, numpy as np
from empirobot.control.empirical import ReliabilityMemory
from empirobot.store import ExperienceStore
m = ReliabilityMemory(scales={"A": np.ones(3)})
with ExperienceStore(sys.argv[1]) as st:
    for k in range(100000):
        i = m.add("A", np.array([k, 0.0, 0.0]), np.full(4, float(k)), "servo")
        st.record_episode({"mode": "autonomous", "success": True, "note": str(k)}, m, [i])
        if k == 20:
            print("running", flush=True)
"""


def test_kill_minus_9_loses_at_most_the_episode_in_flight(tmp_path: Path) -> None:
    path = tmp_path / "e.sqlite3"
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "running"
    time.sleep(0.3)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    with ExperienceStore(path) as st:
        n_ep, n_out = st.count("episodes"), st.count("outputs")
        m = ReliabilityMemory(scales={"A": np.ones(3)})
        st.load_memory(m)
        notes = [e["note"] for e in st.episodes()]
    assert n_ep > 20
    assert n_ep == n_out  # every episode came with its entry, none half-written
    assert notes == [str(k) for k in range(n_ep)]
    np.testing.assert_array_equal(m.q[-1], np.full(4, float(n_ep - 1)))
