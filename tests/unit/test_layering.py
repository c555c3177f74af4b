"""Dependencies point one way: controller imports neither plant_emulator nor hil; only
controller.synthesis may import cvxpy; plant_emulator imports no hil."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def _package_files(name: str) -> list[Path]:
    return sorted((ROOT / name).rglob("*.py"))


def test_controller_imports_neither_plant_nor_harness():
    for path in _package_files("controller"):
        bad = _imports(path) & {"plant_emulator", "hil"}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_only_synthesis_imports_cvxpy():
    for path in _package_files("controller"):
        if "synthesis" in path.parts:
            continue
        assert "cvxpy" not in _imports(path), f"{path.relative_to(ROOT)} imports cvxpy"


def test_plant_emulator_does_not_import_the_harness():
    for path in _package_files("plant_emulator"):
        assert "hil" not in _imports(path), f"{path.relative_to(ROOT)} imports hil"


def test_model_and_law_are_pure():
    io = {"zenoh", "can", "rerun", "time", "socket"}
    for rel in ("plant_emulator/kernel.py", "plant_emulator/friction.py", "controller/law.py"):
        assert not (_imports(ROOT / rel) & io), rel
