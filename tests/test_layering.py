"""The import layering of docs/architecture.md, read from the source with `ast`.

Every module of `empirobot` belongs to a unit (a sub-package or a top-level module) with a
rank; a module may import only units of a lower rank (or its own unit), lazily or not. So
vision, nets, robot and control import no sim, learning or commands; sim imports no
learning or commands; only cli imports commands. Imports of modules that do not exist
(a stale `empirobot.robot.factory` after a move) are caught too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

RANK = {
    "errors": 0,
    "modelfile": 1,
    "datalock": 1,
    "config": 2,
    "datasets": 2,
    "taught": 2,
    "vision": 3,
    "nets": 3,
    "robot": 3,
    "control": 4,
    "sim": 5,
    "store": 5,
    "backends": 6,
    "hardware": 7,
    "learning": 7,
    "report": 8,
    "dashboard": 8,
    "commands": 9,
    "cli": 10,
    "__main__": 11,
}

# top-level modules that form one unit with another (they may import each other)
SAME_UNIT = {"store_doctor": "store"}

# (importing module, imported module): the known exceptions, each with its reason
ALLOWED = {
    # the geometric baseline draws A's outline from the pure geometry of sim.parts (lazily)
    ("empirobot.control.geometric", "empirobot.sim.parts"),
    # the calibrated baseline fits the pinhole camera model (pure geometry of config.camera)
    ("empirobot.control.calibration", "empirobot.sim.camera_model"),
}


def module_name(path: Path, src: Path) -> str:
    parts = path.relative_to(src).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def unit(module: str) -> str:
    name = module.split(".")[1] if "." in module else ""
    return SAME_UNIT.get(name, name)


def imports(path: Path) -> list[tuple[int, str, str]]:
    """(line, module, name) of every absolute import of an empirobot module in the file:
    `import X` gives (X, X), `from X import n` gives (X, X.n); X must exist, X.n is the
    module imported when it is one (else n is a name in X)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found += [(node.lineno, node.module, f"{node.module}.{a.name}") for a in node.names]
    return [f for f in found if f[1].split(".")[0] == "empirobot"]


def is_module(name: str, src: Path) -> bool:
    base = src.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def violations(src: Path) -> list[str]:
    """One line per upward or dangling import under src/empirobot."""
    out = []
    for path in sorted((src / "empirobot").rglob("*.py")):
        me = module_name(path, src)
        for line, module, name in imports(path):
            where = f"{path.relative_to(src)}:{line}"
            if not is_module(module, src):
                out.append(f"{where}: imports {module}, which does not exist")
                continue
            target = name if is_module(name, src) else module
            a, b = unit(me), unit(target)
            if target == "empirobot" or a == b or (me, target) in ALLOWED:
                continue
            if b not in RANK or a not in RANK:
                out.append(f"{where}: {me} or {target} has no layer in RANK (add it)")
            elif RANK[b] >= RANK[a]:
                out.append(f"{where}: {me} imports {target} (layer {b} is not below {a})")
    return out


def test_no_package_imports_upward() -> None:
    assert violations(SRC) == []


def test_every_unit_has_a_layer() -> None:
    root = SRC / "empirobot"
    units = {p.stem for p in root.glob("*.py") if p.stem != "__init__"}
    units |= {p.name for p in root.iterdir() if (p / "__init__.py").is_file()}
    assert units - set(RANK) - set(SAME_UNIT) == set()


FAKE = {
    "empirobot/__init__.py": "",
    "empirobot/errors.py": "",
    "empirobot/vision/__init__.py": "",
    "empirobot/vision/blobs.py": "from empirobot.errors import EmpirobotError\n",
    "empirobot/sim/__init__.py": "",
    "empirobot/sim/cell.py": "from empirobot.vision import blobs\n",
    "empirobot/commands/__init__.py": "",
    "empirobot/cli.py": "from empirobot.commands import register_all\n",
}


@pytest.mark.parametrize(
    ("path", "code", "message"),
    [
        (
            "empirobot/vision/perceive.py",
            "def f():\n    from empirobot.sim.cell import SimCell\n",
            "empirobot.vision.perceive imports empirobot.sim.cell",
        ),
        ("empirobot/sim/x.py", "import empirobot.commands\n", "imports empirobot.commands"),
        ("empirobot/vision/y.py", "from empirobot.robot.factory import make_arm\n", "not exist"),
    ],
)
def test_the_check_catches_an_upward_or_dangling_import(
    tmp_path: Path, path: str, code: str, message: str
) -> None:
    for name, text in FAKE.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    assert violations(tmp_path) == []
    (tmp_path / path).write_text(code)
    found = violations(tmp_path)
    assert len(found) == 1 and message in found[0], found
