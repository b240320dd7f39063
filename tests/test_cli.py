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


# ----------------------------------------------------------------------------- one scheme


def _commands(group=None, prefix=""):  # -> [(name, click command)]
    import typer.main

    group = group or typer.main.get_command(app)
    out = []
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            out += _commands(cmd, f"{prefix}{name} ")
        else:
            out.append((f"{prefix}{name}", cmd))
    return out


def test_every_command_is_registered_through_one_error_mapping() -> None:
    from empirobot.commands import MODULES

    names = [n for n, _ in _commands()]
    for expected in ("identify", "bpnet train", "art1 show", "sim teach", "learn", "run"):
        assert expected in names
    for name, cmd in _commands():
        assert getattr(cmd.callback, "__empirobot_mapped__", False), name
    assert len(MODULES) == len(set(MODULES))


# commands of robot.py and hardware.py until they take _common.SeedOption (the lead's/hw's)
SEED_PENDING = {"demo", "learn", "run", "teach"}


def test_every_seed_option_refuses_a_negative_seed() -> None:
    seeded = [n for n, c in _commands() if any("--seed" in p.opts for p in c.params)]
    assert {"sim snapshot", "sim teach", "bpnet train", "bpnet paper"} <= set(seeded)
    for name in seeded:
        if name in SEED_PENDING:
            continue
        r = runner.invoke(app, [*name.split(), "--seed", "-3"])
        assert r.exit_code == 2 and "greater than or equal to 0" in r.output, (name, r.output)


def test_user_message_maps_user_errors_and_keeps_bugs() -> None:
    import errno

    from empirobot.errors import EmpirobotError
    from empirobot.errors import user_message as error_line

    assert error_line(EmpirobotError("x: bad")) == ("error: x: bad", 1)
    full = OSError(errno.ENOSPC, "No space left on device", "/data/e.sqlite3")
    assert error_line(full) == ("error: /data/e.sqlite3: No space left on device (ENOSPC)", 1)
    ro = OSError(errno.EROFS, "Read-only file system", "m.npz")
    assert error_line(ro) == ("error: m.npz: Read-only file system (EROFS)", 1)
    assert error_line(MemoryError())[1] == 1 and "out of memory" in error_line(MemoryError())[0]
    assert error_line(KeyboardInterrupt()) == ("interrupted", 130)
    assert error_line(ValueError("a bug")) is None
    assert error_line(KeyError("a bug")) is None


def test_a_bug_keeps_its_traceback_and_a_user_error_does_not() -> None:
    import typer

    from empirobot.commands import register_module
    from empirobot.errors import EmpirobotError

    def fails_user() -> None:
        """A user error."""
        raise EmpirobotError("the file x is bad")

    def fails_disk() -> None:
        """A full disk."""
        import errno

        raise OSError(errno.ENOSPC, "No space left on device", "out.png")

    def fails_bug() -> None:
        """A bug."""
        raise ZeroDivisionError("bug")

    module = type(
        "M", (), {"GROUP": None, "COMMANDS": {"a": fails_user, "b": fails_disk, "c": fails_bug}}
    )
    tiny = typer.Typer()
    register_module(tiny, module)
    r = runner.invoke(tiny, ["a"])
    assert r.exit_code == 1 and r.output == "error: the file x is bad\n"
    r = runner.invoke(tiny, ["b"])
    assert r.exit_code == 1 and r.output == "error: out.png: No space left on device (ENOSPC)\n"
    r = runner.invoke(tiny, ["c"])
    assert isinstance(r.exception, ZeroDivisionError)


def test_main_prints_one_line_for_a_user_error(tmp_path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "empirobot", "bpnet", "train", str(tmp_path / "none.csv")],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 1
    assert out.stderr.strip().splitlines() == [f"error: {tmp_path / 'none.csv'}: no such file"]


def test_every_command_has_help() -> None:
    for name, _ in _commands():
        r = runner.invoke(app, [*name.split(), "--help"])
        assert r.exit_code == 0 and "Usage" in r.output, (name, r.output)
