"""The worked examples in the docstrings of the equation functions run and hold: features
(eq. 1-6), a small ART-1 (eq. 7-9) and its simulator's passes, forward and inverse
kinematics; and the small examples of the BPnet simulator's option parsing and CSV files,
why a frame has no blobs, and the names --save-binary gives."""

import doctest
import importlib

import pytest

MODULES = {  # module: the least number of examples it must hold
    "empirobot.vision.features": 8,
    "empirobot.nets.art1": 6,
    "empirobot.nets.art1_simulator": 4,
    "empirobot.nets.bpnet_simulator": 2,
    "empirobot.nets.columns": 2,
    "empirobot.vision.files": 1,
    "empirobot.vision.perceive": 1,
    "empirobot.report.terminal_nets": 2,
    "empirobot.robot.kinematics": 5,
}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} docstring example(s) of {name} failed"
    assert result.attempted >= MODULES[name], f"examples missing from {name}"
