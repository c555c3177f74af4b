"""A run cut at its operator actions and changes of formation: one segment per interval
between them, opened by ``"start"``, ``"operator"`` or ``"formation"`` (``opened_by``), with
the metrics of :mod:`hil.evaluation.metrics` (against the request in force: over its last
half, and ``stuck_s`` and ``settle_s`` over the whole segment, from its start) and
``max_command_step``, the largest change of the top-drive command between two control
periods within it (the step at its opening action included).  The request in force is the
controller's own record of the driller's request where it is given: an action it refused
(a setpoint outside the operator's range) opens a segment but leaves the request as it
was."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from controller.operator import OperatorAction
from hil.evaluation.metrics import request_in_force, run_metrics


def segments(
    t: np.ndarray,
    bit_speed: np.ndarray,
    axial_y: np.ndarray,
    surface_torque: np.ndarray,
    command_t: np.ndarray,
    command: np.ndarray,
    script: list[OperatorAction],
    setpoint: float,
    formation_s: list[float] | None = None,
    request: tuple[np.ndarray, np.ndarray] | None = None,
) -> list[dict[str, Any]]:
    """The segments of a run whose plant signals are (t, ...) and whose published commands
    are (command_t, command), for the operator ``script`` from the initial ``setpoint`` and
    the changes of formation at ``formation_s``; ``request``: the controller's (t, request)
    record, whose value at a segment's end is the request in force over it."""
    end = float(t[-1])
    actions = {a.at_s for a in script if 0.0 < a.at_s < end}
    rock = {at for at in formation_s or () if 0.0 < at < end}
    edges = [0.0, *sorted(actions | rock), end]
    out = []
    engaged = True
    for k, (start, stop) in enumerate(itertools.pairwise(edges)):
        for action in script:
            if abs(action.at_s - start) < 1e-9 or (k == 0 and action.at_s <= 0.0):
                if action.setpoint is not None:
                    setpoint = action.setpoint
                if action.engage is not None:
                    engaged = action.engage
        keep = (t >= start - 1e-9) & (t <= stop + 1e-9)
        if np.count_nonzero(keep) < 2:
            continue
        if request is not None:
            taken = request_in_force(np.array([stop - 1e-9]), *request, setpoint)
            setpoint = float(taken[0])
        row: dict[str, Any] = {
            "start_s": start,
            "end_s": stop,
            "opened_by": "start" if k == 0 else ("operator" if start in actions else "formation"),
            "setpoint": setpoint,
            "engaged": engaged,
        }
        row.update(
            run_metrics(t[keep], bit_speed[keep], axial_y[keep], surface_torque[keep], setpoint)
        )
        inside = np.flatnonzero((command_t >= start - 1e-9) & (command_t <= stop + 1e-9))
        if inside.size:
            first = max(int(inside[0]) - 1, 0)  # the step into the segment counts too
            steps = np.abs(np.diff(command[first : int(inside[-1]) + 1]))
            row["max_command_step"] = float(steps.max()) if steps.size else 0.0
        else:
            row["max_command_step"] = None
        out.append(row)
    return out
