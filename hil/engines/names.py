"""The engines' names and the controllers a run may name, in a module light enough to
import at every command's start."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

OPEN_LOOP = "none"
ENGINES = ("compiled", "runtime")


def controller_names() -> tuple[str, ...]:
    """``none`` (Omega = Omega0) and every registered law."""
    from controller.laws import LAWS

    return (OPEN_LOOP, *sorted(LAWS))


class ControllerChoices(Sequence[str]):
    """:func:`controller_names` read when first used, as argparse's ``choices``: checked
    when ``--controller`` is given, listed when help or an error is printed; a command that
    is not asked about laws never imports them (numpy among them)."""

    def __getitem__(self, index: int) -> str:  # type: ignore[override]
        return controller_names()[index]

    def __len__(self) -> int:
        return len(controller_names())

    def __contains__(self, name: object) -> bool:
        return name in controller_names()

    def __iter__(self) -> Iterator[str]:
        return iter(controller_names())


CONTROLLER_CHOICES = ControllerChoices()
