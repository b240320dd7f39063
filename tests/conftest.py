"""Test settings: a headless matplotlib and the opt-in hardware flag."""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--serial-port", default=None, help="run the hardware tests on a real SSC-32 at this port"
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--serial-port"):
        return
    skip = pytest.mark.skip(reason="hardware test: pass --serial-port PORT to run it")
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def hardware_app():  # -> typer.Typer with only the hardware commands (teach, run, ...)
    """A bare app with the hardware commands registered, for CliRunner tests."""
    import typer

    from empirobot.commands import register_all

    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    register_all(app, only=("hardware",))
    return app
