"""The built-in scenario library: its files and what each shows (its first comment line),
without the config machinery, so listing it is quick."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def builtin_folder() -> Path:
    return Path(str(resources.files("hil.scenarios").joinpath("builtin")))


def builtin_scenarios() -> list[str]:
    return sorted(p.stem for p in builtin_folder().glob("*.toml"))


def scenario_catalogue() -> list[tuple[str, str]]:
    """Each built-in scenario's name and what it shows (its first comment line)."""
    out = []
    for name in builtin_scenarios():
        first = (builtin_folder() / f"{name}.toml").read_text().splitlines()[0]
        out.append((name, first.lstrip("# ").strip()))
    return out
