"""Bounds beyond which no setting of a drilling rig is physical."""

from __future__ import annotations

MAX_SPEED_RAD_S = 300.0  # about 2900 rpm: above any top drive and any bit
MAX_DURATION_S = 1e7  # about 116 days of running
MAX_TAU_S = 60.0  # the torsional wave's travel time along some 200 km of pipe
MAX_CPU = 1023
MAX_ACCELERATION = 10_000.0  # rad/s^2: 300 rad/s in 30 ms
MAX_SEED = 2**32 - 1
