"""The import rules of the tree (docs/architecture.md), checked by parsing every module.

* ``controller`` imports neither ``plant_emulator`` nor ``hil``;
* only ``controller.synthesis`` imports cvxpy; nothing in ``controller`` imports numba (the
  runtime never loads compiled study code);
* ``plant_emulator`` imports no ``hil``, and of the controller only the shared pieces: the
  wire protocol, the links, the process plumbing, settings, telemetry and the well;
* the model's right-hand side, the friction law, the control laws and the command limiter
  are pure: no I/O, no clock.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PLANT_MAY_IMPORT = {
    "controller.wire",
    "controller.transport",
    "controller.process",
    "controller.settings",
    "controller.telemetry",
    "controller.well",
}


def _modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _imports(path: Path) -> set[str]:
    return {name.split(".")[0] for name in _modules(path)}


def _package_files(name: str) -> list[Path]:
    return sorted((ROOT / name).rglob("*.py"))


def test_controller_imports_neither_plant_nor_harness():
    for path in _package_files("controller"):
        bad = _imports(path) & {"plant_emulator", "hil"}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_only_synthesis_imports_cvxpy_and_nothing_in_the_controller_imports_numba():
    for path in _package_files("controller"):
        assert "numba" not in _imports(path), f"{path.relative_to(ROOT)} imports numba"
        if "synthesis" in path.parts:
            continue
        assert "cvxpy" not in _imports(path), f"{path.relative_to(ROOT)} imports cvxpy"


def test_plant_emulator_imports_only_the_shared_controller_modules():
    for path in _package_files("plant_emulator"):
        assert "hil" not in _imports(path), f"{path.relative_to(ROOT)} imports hil"
        for name in _modules(path):
            if name.split(".")[0] != "controller":
                continue
            assert any(name == m or name.startswith(m + ".") for m in PLANT_MAY_IMPORT), (
                f"{path.relative_to(ROOT)} imports {name}"
            )


def test_model_laws_and_limiter_are_pure():
    io = {"zenoh", "can", "rerun", "time", "socket", "threading", "logging"}
    pure = [
        ROOT / "plant_emulator/kernel.py",
        ROOT / "plant_emulator/friction.py",
        ROOT / "controller/safety.py",
        *sorted((ROOT / "controller/laws").glob("*.py")),
    ]
    assert len(pure) >= 6
    for path in pure:
        assert not (_imports(path) & io), path.relative_to(ROOT)


def test_the_layering_rule_would_catch_a_violation(tmp_path):
    """The checks above parse real imports: a module that breaks a rule is seen."""
    bad = tmp_path / "bad.py"
    bad.write_text("from controller.core import ControllerCore\nimport zenoh.ext\n")
    assert _modules(bad) == {"controller.core", "zenoh.ext"}
    assert not any("controller.core".startswith(m) for m in PLANT_MAY_IMPORT)
