"""What each mutant changes, read from the mutated copy mutmut writes (``mutants/``).

mutmut numbers a function's mutants in order, so a change to the function renumbers them,
and an equivalent mutant named by its number would come to name another.  The change
itself (the lines of the original function it replaces, and what it puts there) does not
move: ``benchmarks/mutation_equivalent.toml`` names equivalent mutants by it.

A change reads ``MODULE.QUALNAME: after CONTEXT: BEFORE -> AFTER``: the function, the line
before the change (one line can stand in several places), and each side's changed lines,
stripped and joined by `` / `` (a side with no line is ``(none)``).
"""

from __future__ import annotations

import ast
import difflib
from pathlib import Path

MARK = "__mutmut_"


def _qualname(mangled: str) -> str:
    """``xǁClassǁmethod`` -> ``Class.method``; ``x_function`` -> ``function``."""
    if mangled.startswith("xǁ"):
        return ".".join(part for part in mangled[2:].split("ǁ") if part)
    return mangled.removeprefix("x_")


def _side(lines: list[str]) -> str:
    return " / ".join(lines) if lines else "(none)"


def mutant_changes(work: Path, module: str) -> dict[str, str]:
    """Each mutant of ``module`` (a path like ``controller/core.py``) in the run's copy
    ``work``, by mutmut's name, with its change."""
    source = (work / "mutants" / module).read_text()
    dotted = module.removesuffix(".py").replace("/", ".")
    bodies: dict[str, list[str]] = {}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and MARK in node.name:
            text = ast.get_source_segment(source, node) or ""
            bodies[node.name] = text.splitlines()[1:]  # the def line names the mutant
    changes = {}
    for name, body in bodies.items():
        base, _, tag = name.rpartition(MARK)
        original = bodies.get(f"{base}{MARK}orig")
        if tag == "orig" or original is None:
            continue
        diff = [line for line in difflib.ndiff(original, body) if not line.startswith("? ")]
        before = [line[2:].strip() for line in diff if line.startswith("- ")]
        after = [line[2:].strip() for line in diff if line.startswith("+ ")]
        first = next((i for i, line in enumerate(diff) if line[:2] in ("- ", "+ ")), 0)
        context = next((diff[i][2:].strip() for i in range(first - 1, -1, -1)), "(start)")
        changes[f"{dotted}.{name}"] = (
            f"{dotted}.{_qualname(base)}: after {context}: {_side(before)} -> {_side(after)}"
        )
    return changes
