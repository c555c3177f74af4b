"""A value moved toward its goal by at most a step: the rate limit every ramp of the rig
shares (the gateway's command rate and deadman, the WOB command)."""

from __future__ import annotations


def toward(start: float, goal: float, step: float) -> float:
    """``goal``, or ``start`` moved at most ``step`` towards it."""
    return min(max(goal, start - step), start + step)
