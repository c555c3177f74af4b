"""The import rules of the tree (docs/architecture.md), checked by parsing every module.

* floors, lowest first: ``rigkit`` (the shared floor), then ``controller`` and
  ``plant_emulator`` side by side (peers: neither imports the other), then ``hil``, then
  ``stickslip`` (the flat API that only names what lies below); inside
  ``hil`` its rooms are floors too (:data:`HIL_FLOORS`).  No module imports a floor above
  its own, and no import (at the top of a module or inside a function) closes a circle;
* only ``hil.certify.synthesis`` imports cvxpy; nothing in ``rigkit`` or ``controller``
  imports numba (the runtime never loads compiled study code);
* the model's right-hand side, the friction law, the control laws and the command limiter
  are pure: no I/O, no clock.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("rigkit", "controller", "plant_emulator", "hil", "stickslip")
FLOORS = {"rigkit": 0, "controller": 1, "plant_emulator": 1, "hil": 2, "stickslip": 3}
HIL_FLOORS = (
    ("hil.units",),
    ("hil.evaluation",),
    ("hil.plots",),
    ("hil.scenarios",),
    ("hil.engines",),
    ("hil.review",),
    ("hil.harness",),
    ("hil.studies",),
    ("hil.certify", "hil.calibration"),
    ("hil.reference",),
    ("hil.cli", "hil.__main__"),
)


def _module_files() -> dict[str, Path]:
    modules = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


MODULES = _module_files()


def _imported_names(path: Path) -> set[str]:
    """Every module a file imports, at its top or inside a function, with ``from a import
    b`` giving ``a.b`` too (b may be a module)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _ours(name: str) -> str | None:
    """The module of the tree ``name`` is, or lies in (None: not ours)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _graph() -> dict[str, set[str]]:
    graph = {}
    for module, path in MODULES.items():
        targets = {_ours(name) for name in _imported_names(path)}
        graph[module] = {t for t in targets if t is not None and t != module}
    return graph


def _floor(module: str) -> tuple[int, int]:
    top = module.split(".")[0]
    inner = 0
    if top == "hil" and module != "hil":
        inner = next(
            i
            for i, room in enumerate(HIL_FLOORS)
            if any(module == r or module.startswith(r + ".") for r in room)
        )
    return FLOORS[top], inner


def _upward(graph: dict[str, set[str]]) -> list[str]:
    return [
        f"{a} imports {b}" for a, targets in graph.items() for b in targets if _floor(b) > _floor(a)
    ]


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _third_party(path: Path) -> set[str]:
    return {name.split(".")[0] for name in _imported_names(path)}


def test_every_module_has_a_floor():
    for module in MODULES:
        _floor(module)


def test_no_module_imports_a_floor_above_its_own():
    assert _upward(_graph()) == []


def test_the_controller_and_the_plant_never_import_each_other():
    graph = _graph()
    for a, targets in graph.items():
        for b in targets:
            pair = {a.split(".")[0], b.split(".")[0]}
            assert pair != {"controller", "plant_emulator"}, f"{a} imports {b}"


def test_no_import_closes_a_circle():
    assert _circles(_graph()) == []


def test_only_synthesis_imports_cvxpy_and_the_runtime_never_imports_numba():
    for module, path in MODULES.items():
        used = _third_party(path)
        if module.split(".")[0] in ("rigkit", "controller"):
            assert "numba" not in used, f"{module} imports numba"
        if not module.startswith("hil.certify.synthesis"):
            assert "cvxpy" not in used, f"{module} imports cvxpy"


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
        assert not (_third_party(path) & io), path.relative_to(ROOT)


def test_the_rules_would_catch_a_violation():
    """The checks above see a real upward import, a circle and a peer import."""
    graph = {
        "rigkit.well": {"controller.core"},
        "controller.core": {"rigkit.well", "plant_emulator.kernel"},
        "plant_emulator.kernel": set(),
        "hil.engines.simulate": {"hil.studies.compare"},
        "hil.studies.compare": set(),
    }
    upward = _upward(graph)
    assert "rigkit.well imports controller.core" in upward
    assert "hil.engines.simulate imports hil.studies.compare" in upward
    assert _circles(graph) == [["controller.core", "rigkit.well"]]
    assert _ours("rigkit.well.Well") == "rigkit.well"


@pytest.mark.process
def test_the_flat_api_names_every_entry_and_imports_nothing_until_asked():
    import subprocess
    import sys

    probe = (
        "import sys, stickslip; heavy = [m for m in ('numba', 'hil.engines.simulate') "
        "if m in sys.modules]; print(heavy); stickslip.simulate; print('numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["[]", "True"]
    import stickslip

    assert sorted(stickslip.__all__) == sorted(stickslip._WHERE)
    for name in stickslip.__all__:
        assert getattr(stickslip, name) is not None
