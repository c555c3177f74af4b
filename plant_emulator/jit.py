"""numba's ``njit`` with an on-disk cache that knows what a compiled function reads.

numba stamps a cached function with its own source file only, so a kernel that calls a
function of another module (the compiled loop calling the sensing path, the law, the
command limiter) would go on running the old code after that module changed.  Every
module that compiles imports ``njit`` from here, which installs a locator first: it keeps
numba's ``__pycache__`` place, but stamps a project function with the sources of its own
module and of every project module that module imports at its top, transitively (and of
the modules named in the function's ``depends_on``, for a loop compiled around a law).
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
from collections.abc import Callable, Iterable
from functools import cache
from pathlib import Path
from typing import Any

from numba import config, njit
from numba.core.caching import CacheImpl, InTreeCacheLocator

__all__ = ["njit", "stamped_by"]

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("controller", "hil", "plant_emulator", "rigkit")
_IMPORT = re.compile(
    r"^(?:from[ \t]+([\w.]+)[ \t]+import[ \t]+\(?([\w \t,]*)|import[ \t]+([\w.]+))", re.M
)


def _project(name: str) -> bool:
    return name.split(".")[0] in PACKAGES


def _source(module: str) -> Path | None:
    """The file of a project module, loaded or not (found as the import system would)."""
    loaded = getattr(sys.modules.get(module), "__file__", None)
    if loaded is not None:
        return Path(loaded)
    base = ROOT.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(module: str) -> set[str]:
    """The project modules ``module`` imports at the top of its file."""
    path = _source(module)
    if path is None:
        return set()
    found: set[str] = set()
    for match in _IMPORT.finditer(path.read_text(encoding="utf-8")):
        base = match[1] or match[3]
        found.add(base)
        for name in (match[2] or "").replace(",", " ").split():
            found.add(f"{base}.{name}")  # kept only if it is a module
    return {name for name in found if _project(name) and _source(name) is not None}


@cache
def _closure(module: str) -> frozenset[str]:
    """``module`` and the project modules it imports, transitively."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        if name not in seen:
            seen.add(name)
            todo.extend(_imports(name) - seen)
    return frozenset(seen)


def source_stamp(modules: Iterable[str]) -> str:
    """A hash of the sources of ``modules`` and of all they import in the project."""
    return _stamp(frozenset().union(*(_closure(m) for m in modules)))


@cache
def _stamp(names: frozenset[str]) -> str:
    digest = hashlib.sha256()
    for name in sorted(names):
        path = _source(name)
        if path is not None:
            digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


class ProjectCacheLocator(InTreeCacheLocator):
    """numba's in-tree locator (or ``NUMBA_CACHE_DIR`` when set), the stamp taken over the
    function's module closure."""

    def __init__(self, py_func: Callable[..., Any], py_file: str) -> None:
        super().__init__(py_func, py_file)
        chosen = getattr(config, "CACHE_DIR", "")  # NUMBA_CACHE_DIR
        if chosen:
            self._cache_path = os.path.join(chosen, self.get_suitable_cache_subpath(py_file))
        self._modules = (py_func.__module__, *getattr(py_func, "depends_on", ()))

    def get_source_stamp(self) -> str:
        return source_stamp(self._modules)

    @classmethod
    def from_function(cls, py_func: Callable[..., Any], py_file: str) -> Any:
        if not _project(getattr(py_func, "__module__", None) or ""):
            return None
        if not Path(py_file).resolve().is_relative_to(ROOT):
            return None
        return super().from_function(py_func, py_file)


def stamped_by(function: Callable[..., Any], modules: Iterable[str]) -> Callable[..., Any]:
    """``function``, its cache stamp also covering ``modules`` (read as its globals)."""
    function.depends_on = tuple(modules)  # type: ignore[attr-defined]
    return function


if ProjectCacheLocator not in CacheImpl._locator_classes:
    CacheImpl._locator_classes.insert(0, ProjectCacheLocator)
