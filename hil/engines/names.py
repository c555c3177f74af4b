"""The engines' names and the controllers a run may name, in a module light enough to
import at every command's start."""

from __future__ import annotations

OPEN_LOOP = "none"
ENGINES = ("compiled", "runtime")


def controller_names() -> tuple[str, ...]:
    """``none`` (Omega = Omega0) and every registered law."""
    from controller.laws import LAWS

    return (OPEN_LOOP, *sorted(LAWS))
