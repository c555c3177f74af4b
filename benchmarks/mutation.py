"""Mutation score of the modules that decide what the top drive does (mutmut 3).

For each group below, a copy of the checkout gets a ``[tool.mutmut]`` table naming the
group's modules and the tests that exercise them; ``mutmut run`` mutates every function
(operators, constants, comparisons, arguments, returns) and runs, for each mutant, the
selected tests that call the mutated function.  A mutant the tests do not notice
"survives".  The score of a module is killed / (mutants - equivalent), the equivalent
mutants being those listed in ``benchmarks/mutation_equivalent.toml`` with a reason: by
their change (``[equivalent_changes]``, :mod:`mutant_changes`: it survives the function's
other edits) or, for the modules not yet moved to that, by mutmut's name (``[equivalent]``,
which a change to the function renumbers).  Each survivor is printed with its change.

Numba: mutmut leaves decorated functions alone, and numba cannot compile its
trampolines, so every group runs with ``NUMBA_DISABLE_JIT=1`` (``njit`` is then the
identity); for the kernel, whose functions are all ``@njit``, the copy's decorators are
removed (the same code, run as plain Python) and a seeded sample of its mutants is run,
pure-Python kernels being slow.

Run: ``make mutation`` (not in CI: about 45 minutes on two cores) or
``.venv/bin/python benchmarks/mutation.py [--groups wire phi ...] [--kernel-sample N]``.
Prints a table per module and the surviving mutants; ``--json FILE`` writes it all.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mutant_changes import mutant_changes

ROOT = Path(__file__).resolve().parents[1]
EQUIVALENT = Path(__file__).with_name("mutation_equivalent.toml")
MUTMUT = Path(sys.executable).with_name("mutmut")


@dataclass(frozen=True)
class Group:
    modules: tuple[str, ...]
    tests: tuple[str, ...]
    target: float  # the score to reach
    strip_njit: bool = False
    sample: int | None = None  # run this many mutants, drawn with a fixed seed


UNIT = "tests/unit/"
FAST_TIER = "not (process or browser or root or slow)"
GROUPS: dict[str, Group] = {
    "law": Group(
        ("controller/laws/base.py", "controller/laws/paper.py", "controller/laws/product.py"),
        (
            UNIT + "test_law.py",
            UNIT + "test_product_law.py",
            UNIT + "test_floor.py",
            UNIT + "test_controller_core.py",
            UNIT + "test_safety_states.py",
        ),
        0.95,
    ),
    "safety": Group(
        ("controller/safety.py", "controller/core.py"),
        (
            UNIT + "test_controller_core.py",
            UNIT + "test_safety_states.py",
            UNIT + "test_measurement_gate.py",
            UNIT + "test_command_gate.py",
            UNIT + "test_safety_rules.py",
            UNIT + "test_core_paths.py",
            UNIT + "test_plausibility_rules.py",
            UNIT + "test_sequence.py",
            UNIT + "test_properties.py",
        ),
        0.95,
    ),
    "delay_line": Group(
        ("controller/delay_line.py",),
        (UNIT + "test_delay_line.py", UNIT + "test_properties.py", UNIT + "test_safety_states.py"),
        0.95,
    ),
    "sensing": Group(
        ("controller/observer.py", "controller/clock_sync.py"),
        (
            UNIT + "test_observer.py",
            UNIT + "test_observer_rules.py",
            UNIT + "test_clock_sync.py",
            UNIT + "test_clock_rules.py",
        ),
        0.95,
    ),
    "wire": Group(
        ("rigkit/wire.py",),
        (
            UNIT + "test_wire.py",
            UNIT + "test_wire_golden.py",
            UNIT + "test_wire_schema.py",
            UNIT + "test_properties.py",
        ),
        0.95,
    ),
    "phi": Group(("hil/certify/synthesis/phi.py",), (UNIT + "test_certificate.py",), 0.95),
    "metrics": Group(
        ("hil/evaluation/metrics.py",), (UNIT + "test_metrics.py", UNIT + "test_status.py"), 0.90
    ),
    "well": Group(
        ("rigkit/well.py",),
        (
            UNIT + "test_well.py",
            UNIT + "test_well_rules.py",
            UNIT + "test_drillstring_model.py",
            "tests/integration/test_kernel_references.py",
        ),
        0.90,
    ),
    "friction": Group(
        ("plant_emulator/friction.py",),
        (
            UNIT + "test_well.py",
            UNIT + "test_well_rules.py",
            UNIT + "test_drillstring_model.py",
            "tests/integration/test_kernel_references.py",
        ),
        0.90,
    ),
    "kernel": Group(
        ("plant_emulator/kernel.py",),
        (UNIT + "test_drillstring_model.py", "tests/integration/test_kernel_references.py"),
        0.80,
        strip_njit=True,
        sample=60,
    ),
}
NJIT_LINE = re.compile(r"^\s*@njit\(.*\)\s*$", re.MULTILINE)


def _copy_checkout(into: Path) -> None:
    files = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True
    ).stdout.split(b"\0")
    for name in filter(None, files):
        source = ROOT / name.decode()
        if source.is_file():
            target = into / name.decode()
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(source.read_bytes())


def _configure(work: Path, group: Group) -> None:
    sources = sorted({m.split("/")[0] + "/" for m in group.modules})
    table = {
        "source_paths": sources,
        "only_mutate": list(group.modules),
        "also_copy": [
            "rigkit/",
            "controller/",
            "plant_emulator/",
            "hil/",
            "stickslip/",
            "deploy/",
            "benchmarks/",
            "docs/",
        ],
        "pytest_add_cli_args_test_selection": list(group.tests),
        # the fast tier's selection (make test-fast): its scores are the suite's
        "pytest_add_cli_args": ["-p", "no:cacheprovider", "-q", "-x", "-m", FAST_TIER],
    }
    lines = ["", "[tool.mutmut]"] + [f"{k} = {json.dumps(v)}" for k, v in table.items()]
    with open(work / "pyproject.toml", "a") as file:
        file.write("\n".join(lines) + "\n")
    if group.strip_njit:
        for module in group.modules:
            path = work / module
            path.write_text(NJIT_LINE.sub("", path.read_text()))


def _mutmut(work: Path, env: dict[str, str], *args: str, check: bool = True) -> str:
    run = subprocess.run(
        [str(MUTMUT), *args], cwd=work, env=env, capture_output=True, text=True, timeout=7200
    )
    if check and run.returncode != 0:
        said = run.stdout[-3000:] + run.stderr[-3000:]
        raise RuntimeError(f"mutmut {' '.join(args)} failed:\n{said}")
    return run.stdout


def _mutant_names(work: Path) -> list[str]:
    names = []
    for meta in sorted((work / "mutants").rglob("*.meta")):
        names += sorted(json.loads(meta.read_text())["exit_code_by_key"])
    return names


@dataclass
class Result:
    group: str
    module: str
    statuses: dict[str, str] = field(default_factory=dict)
    changes: dict[str, str] = field(default_factory=dict)  # mutant: its change

    def score(self, equivalent: dict[str, str], by_change: dict[str, str]) -> dict[str, Any]:
        counted = {
            n: s
            for n, s in self.statuses.items()
            if n not in equivalent and self.changes.get(n) not in by_change
        }
        killed = sum(s in ("killed", "timeout") for s in counted.values())
        total = len(counted)
        return {
            "module": self.module,
            "mutants": len(self.statuses),
            "equivalent": len(self.statuses) - total,
            "killed": killed,
            "score": killed / total if total else None,
            "survived": sorted(n for n, s in counted.items() if s not in ("killed", "timeout")),
            "changes": {n: self.changes.get(n, "") for n, s in counted.items() if s == "survived"},
        }


def run_group(
    name: str, group: Group, children: int, sample: int | None, out: Path
) -> list[Result]:
    """One group in its own copy ``out / name`` (kept: ``mutmut show NAME`` there shows
    a mutant's diff)."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "RERUN_ANALYTICS": "0"}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    work = out / name
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    _copy_checkout(work)
    _configure(work, group)
    chosen: list[str] = []
    if sample is not None:
        # generate the mutants (a filter that matches nothing stops mutmut after it)
        _mutmut(work, env, "run", "no-such-mutant", check=False)
        names = _mutant_names(work)
        chosen = sorted(random.Random(14).sample(names, min(sample, len(names))))
    _mutmut(work, env, "run", "--max-children", str(children), *chosen)
    listing = _mutmut(work, env, "results", "--all", "true")
    results = {m: Result(name, m) for m in group.modules}
    for line in listing.splitlines():
        if ":" not in line:
            continue
        mutant, status = (part.strip() for part in line.rsplit(":", 1))
        module = mutant.split(".x")[0].replace(".", "/") + ".py"
        if module in results and (not chosen or mutant in chosen):
            results[module].statuses[mutant] = status
    for module, result in results.items():
        result.changes = mutant_changes(work, module)
    return list(results.values())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--groups", nargs="+", choices=sorted(GROUPS), default=sorted(GROUPS))
    parser.add_argument("--children", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--kernel-sample", type=int, default=GROUPS["kernel"].sample)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "mutation")
    args = parser.parse_args()
    declared = tomllib.loads(EQUIVALENT.read_text())
    equivalent = declared.get("equivalent", {})
    by_change = declared.get("equivalent_changes", {})
    report = []
    for name in args.groups:
        group = GROUPS[name]
        started = time.monotonic()
        sample = args.kernel_sample if group.sample is not None else None
        for result in run_group(name, group, args.children, sample, args.out):
            row = result.score(equivalent, by_change)
            row.update(group=name, target=group.target, seconds=time.monotonic() - started)
            row["sampled"] = sample
            report.append(row)
            print(
                f"{row['module']:<34} {row['killed']:>4} / {row['mutants'] - row['equivalent']:<4}"
                f" ({row['equivalent']} equivalent)  score "
                f"{'-' if row['score'] is None else format(row['score'], '.1%')}"
                f"  target {group.target:.0%}" + (f"  sample {sample}" if sample else ""),
                flush=True,
            )
    print("\nsurviving mutants, each with its change (mutmut show NAME in a run's copy):")
    for row in report:
        for mutant in row["survived"]:
            print(f"  {mutant}\n      {row['changes'].get(mutant, '')}")
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
