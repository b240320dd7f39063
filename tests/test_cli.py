"""The command line: --help, --version, python -m empirobot, and a fast --help."""

import subprocess
import sys

from typer.testing import CliRunner

from empirobot import __version__
from empirobot.cli import app

runner = CliRunner()


def test_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.output.strip() == f"empirobot {__version__}"


def test_help_lists_usage() -> None:
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    assert "Usage" in result.output


def test_python_dash_m() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "empirobot", "--version"], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == f"empirobot {__version__}"


def test_help_does_not_import_heavy_modules() -> None:
    code = (
        "import sys; from empirobot.cli import app\n"
        "heavy = [m for m in ('numpy', 'cv2', 'matplotlib', 'scipy') if m in sys.modules]\n"
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
