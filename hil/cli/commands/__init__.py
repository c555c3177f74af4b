"""The commands of ``stickslip``, one module each, in the order ``--help`` lists them.

Registering a command is one line here: the module's :class:`~hil.cli.registry.Command`
in :data:`REGISTERED`.
"""

from __future__ import annotations

from hil.cli.commands import (
    calibrate,
    certificates,
    compare,
    constants,
    demo,
    figures,
    hil_runs,
    repair,
    review,
    simulate,
    studies,
    sweep,
    writer_key,
)
from hil.cli.registry import Command

REGISTERED: tuple[Command, ...] = (
    constants.COMMAND,
    simulate.COMMAND,
    sweep.COMMAND,
    certificates.VERIFY,
    certificates.SYNTHESIZE,
    certificates.ENVELOPE,
    certificates.ANALYZE,
    hil_runs.COMMAND,
    review.COMMAND,
    repair.COMMAND,
    demo.COMMAND,
    compare.COMMAND,
    studies.MAP,
    studies.MONTECARLO,
    calibrate.CALIBRATE,
    calibrate.REPLAY,
    figures.COMMAND,
    writer_key.COMMAND,
)
