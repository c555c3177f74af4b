"""A test's marks say what it uses (a process, the network, a browser, root, the solver),
not which folder it sits in: the tiers select by them (``make test-fast`` leaves out
``process``, ``browser``, ``root`` and ``slow``), so a mark left off would put a
process test in the fast tier.  Each test function is read with ``ast``: the names it and
the module's helpers it calls use, and the fixtures it takes, each imply a mark.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]

# a name used (called, or taken as a fixture) -> the mark it implies
USES = {
    "process": {
        "run_hil",
        "HilSession",
        "Popen",
        "start_service",
        "start_can_server",
        "service_main_process",
        "rig",
        "services",
        "hil_run",
        "shared_run",
    },
    "network": {
        "ZenohSession",
        "RemoteServer",
        "HmiThread",
        "hmi_bench",
        "bench",
        "secure_bench",
        "free_port",
        "link_pair",
    },
    "browser": {"headless_chromium", "webdriver"},
    "root": {"netns", "full_disk", "unshare", "two_hosts"},
    "solver": {"run_synthesize", "synthesize_gains", "solve_certificate", "cvxpy"},
}
SUBPROCESS_CALLS = {"run", "Popen", "check_output", "check_call"}


def _called_names(node: ast.AST) -> set[str]:
    names: set[str] = set()
    for sub in ast.walk(node):
        if isinstance(sub, ast.Call):
            func = sub.func
            if isinstance(func, ast.Name):
                names.add(func.id)
            elif isinstance(func, ast.Attribute):
                names.add(func.attr)
                if isinstance(func.value, ast.Name) and func.value.id == "subprocess":
                    names.add("Popen" if func.attr in SUBPROCESS_CALLS else func.attr)
        elif isinstance(sub, ast.Name):
            names.add(sub.id)
    return names


def _marks(decorators: list[ast.expr]) -> set[str]:
    found = set()
    for d in decorators:
        for sub in ast.walk(d):
            parent = getattr(sub, "value", None)
            if isinstance(sub, ast.Attribute) and getattr(parent, "attr", None) == "mark":
                found.add(sub.attr)
    return found


def _module_marks(tree: ast.Module) -> set[str]:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "pytestmark" for t in node.targets
        ):
            value = node.value
            items = value.elts if isinstance(value, ast.List | ast.Tuple) else [value]
            return _marks(list(items))
    return set()


def _needed(names: set[str]) -> set[str]:
    return {mark for mark, triggers in USES.items() if names & triggers}


def _functions(tree: ast.Module) -> dict[str, ast.FunctionDef]:
    return {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}


def _uses(fn: ast.FunctionDef, helpers: dict[str, ast.FunctionDef], depth: int = 2) -> set[str]:
    names = _called_names(fn) | {a.arg for a in fn.args.args}
    if depth:
        for name in list(names):
            if name in helpers and helpers[name] is not fn:
                names |= _uses(helpers[name], helpers, depth - 1)
    return names


def missing_marks(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    module = _module_marks(tree)
    helpers = _functions(tree)
    out = []
    for name, fn in helpers.items():
        if not name.startswith("test_"):
            continue
        lacking = _needed(_uses(fn, helpers)) - module - _marks(fn.decorator_list)
        if lacking:
            out.append(f"{path.name}::{name} needs {sorted(lacking)}")
    return out


def test_every_test_is_marked_with_what_it_uses():
    files = sorted(TESTS.rglob("test_*.py"))
    assert len(files) > 60
    problems = [line for path in files for line in missing_marks(path)]
    assert problems == []


def test_the_rule_sees_a_process_behind_a_helper(tmp_path):
    sample = tmp_path / "test_sample.py"
    sample.write_text(
        "import subprocess\n"
        "def _start():\n    return subprocess.run(['true'])\n"
        "def test_a():\n    _start()\n"
        "@pytest.mark.process\ndef test_b():\n    _start()\n"
        "def test_c(bench):\n    pass\n"
    )
    problems = [p.split("::")[1] for p in missing_marks(sample)]
    assert problems == ["test_a needs ['process']", "test_c needs ['network']"]


@pytest.mark.parametrize("mark", sorted(USES))
def test_every_mark_is_declared(mark, pytestconfig):
    declared = {line.split(":")[0] for line in pytestconfig.getini("markers")}
    assert mark in declared
