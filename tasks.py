"""One-line entry points for a fresh machine: `python3 tasks.py demo` and `python3 tasks.py test`.

Each creates `.venv` (stdlib venv) when it is missing, installs empirobot into it in editable
mode with the extras the task needs (again only when pyproject.toml changed), then runs the
task inside it. Only Python 3.11+ is needed on the machine.
"""

from __future__ import annotations

import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / ("python.exe" if os.name == "nt" else "python")

EXTRAS = {"demo": "", "test": "[dev]", "bench": "[dev,bench]"}


def ensure_venv(extras: str) -> None:
    """Create .venv and install the package with `extras` unless already up to date."""
    if sys.version_info < (3, 11):  # noqa: UP036 - this file is what an old Python runs
        sys.exit(f"empirobot needs Python 3.11 or newer; this is {sys.version.split()[0]}")
    if not PY.exists():
        print(f"creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    stamp = VENV / f".installed{extras or '[core]'}"
    pyproject = ROOT / "pyproject.toml"
    if stamp.exists() and stamp.stat().st_mtime >= pyproject.stat().st_mtime:
        return
    print(f"installing empirobot{extras} into {VENV}", flush=True)
    quiet = ["-q", "--disable-pip-version-check"]
    cmd = [str(PY), "-m", "pip", "install", *quiet, "-e", f".{extras}"]
    subprocess.run(cmd, cwd=ROOT, check=True)
    stamp.touch()


def main(argv: list[str]) -> int:
    """Run `demo`, `test` or `bench` with any further arguments passed through."""
    if not argv or argv[0] not in EXTRAS:
        print("usage: python3 tasks.py demo|test|bench [ARGS...]", file=sys.stderr)
        return 2
    task, rest = argv[0], argv[1:]
    ensure_venv(EXTRAS[task])
    env = dict(os.environ, MPLBACKEND="Agg")
    if task == "demo":
        cmd = [str(BIN / "empirobot"), "demo", *rest]
    elif task == "test":
        cmd = [str(PY), "-m", "pytest", "-q", *rest]
    else:
        cmd = [str(PY), "benchmarks/run_all.py", *rest]
    return subprocess.run(cmd, cwd=ROOT, env=env).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
