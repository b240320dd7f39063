"""A learning run killed with SIGKILL loses at most the episode in flight and resumes."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from empirobot.control.empirical import ReliabilityMemory
from empirobot.store import ExperienceStore


def episodes_in(db: Path) -> int:
    try:
        with sqlite3.connect(db, timeout=5) as con:
            return int(con.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])
    except sqlite3.Error:
        return 0


def run_learn(data: Path, episodes: int) -> subprocess.Popen:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    return subprocess.Popen(
        [sys.executable, "-m", "empirobot", "learn", "--episodes", str(episodes), "--data",
         str(data)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
    )  # fmt: skip


def test_kill_minus_9_mid_run_then_resume(tmp_path: Path) -> None:
    data = tmp_path / "robot"
    db = data / "experience.sqlite3"
    proc = run_learn(data, 500)
    deadline = time.monotonic() + 120
    while episodes_in(db) < 8 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert episodes_in(db) >= 8, "the run did not get going"
    # the database is consistent: every episode's memory entries were written with it
    with ExperienceStore(db) as store:
        n_episodes = store.count("episodes")
        memory = ReliabilityMemory(scales={"A": np.ones(3), "B": np.ones(2)})
        n_outputs = store.load_memory(memory)
        assert store.count("taught") == 38  # 19 poses of A and of B
    assert n_outputs >= n_episodes  # at least one entry per finished episode
    assert np.all((np.array(memory.r) >= 0) & (np.array(memory.r) <= 1))
    assert (data / "models" / "robot.npz").is_file()
    assert not list((data / "models").glob("*.tmp"))  # no half-written model left behind
    # it resumes from the store: no new teaching, the episodes continue
    out = subprocess.run(
        [sys.executable, "-m", "empirobot", "learn", "--episodes", "3", "--data", str(data)],
        capture_output=True, text=True, env=dict(os.environ, OPENBLAS_NUM_THREADS="1"),
        timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "teaching 19 poses" not in out.stdout
    with ExperienceStore(db) as store:
        assert store.count("episodes") == n_episodes + 3
        assert store.count("taught") == 38
