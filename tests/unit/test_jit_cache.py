"""numba's disk cache stamped with everything a compiled function reads: its module and
the project modules that module imports, transitively, and a law's module for the loop
compiled around it; a change in any of them changes the stamp."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from plant_emulator import jit
from plant_emulator.jit import ProjectCacheLocator, source_stamp, stamped_by


def test_the_compiled_loop_is_stamped_by_what_it_calls():
    closure = jit._closure("hil.engines.fast_loop")
    for module in (
        "hil.engines.sensing",
        "controller.delay_line",
        "controller.safety",
        "plant_emulator.kernel",
        "plant_emulator.top_drive",
    ):
        assert module in closure, module
    assert jit._closure("plant_emulator.kernel") == {"plant_emulator.kernel", "plant_emulator.jit"}


def test_a_law_loop_is_kept_per_law_and_stamped_by_the_law():
    from controller.laws.paper import PaperLaw
    from hil.engines.fast_loop import compiled_loop

    loop = compiled_loop(PaperLaw)
    assert loop.py_func.__name__ == "run_law_loop_PaperLaw"
    assert loop.py_func.depends_on == ("controller.laws.paper",)
    locator = ProjectCacheLocator.from_function(loop.py_func, loop.py_func.__code__.co_filename)
    assert locator is not None
    assert locator.get_source_stamp() == source_stamp(
        ["hil.engines.fast_loop", "controller.laws.paper"]
    )


def test_functions_outside_the_project_keep_numbas_own_locators():
    assert ProjectCacheLocator.from_function(np.mean, np.__file__) is None


@pytest.fixture
def probe_modules(tmp_path, monkeypatch):
    """rigkit._probe_a imports rigkit._probe_b, which imports nothing of the project."""
    files = {}
    for name, text in {
        "_probe_a": "from rigkit._probe_b import VALUE\nimport numpy\n",
        "_probe_b": "VALUE = 1\n",
    }.items():
        path = tmp_path / f"{name}.py"
        path.write_text(text)
        module = types.ModuleType(f"rigkit.{name}")
        module.__file__ = str(path)
        monkeypatch.setitem(sys.modules, f"rigkit.{name}", module)
        files[name] = path
    jit._closure.cache_clear()
    jit._stamp.cache_clear()
    yield files
    jit._closure.cache_clear()
    jit._stamp.cache_clear()


def test_a_change_in_an_imported_module_changes_the_stamp(probe_modules):
    assert jit._closure("rigkit._probe_a") == {"rigkit._probe_a", "rigkit._probe_b"}
    before = source_stamp(["rigkit._probe_a"])
    probe_modules["_probe_b"].write_text("VALUE = 2\n")
    jit._stamp.cache_clear()  # a process reads its sources once; the next one sees this
    assert source_stamp(["rigkit._probe_a"]) != before


def test_stamped_by_adds_the_modules_a_function_reads_as_globals(probe_modules):
    def kernel() -> None:
        pass

    kernel.__module__ = "rigkit._probe_b"
    stamped_by(kernel, ["rigkit._probe_a"])
    locator = ProjectCacheLocator(kernel, str(probe_modules["_probe_b"]))
    before = locator.get_source_stamp()
    probe_modules["_probe_a"].write_text("from rigkit._probe_b import VALUE\nX = 3\n")
    jit._stamp.cache_clear()
    assert locator.get_source_stamp() != before
