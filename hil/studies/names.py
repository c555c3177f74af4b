"""The names the CLI offers before any study runs (the compare grid and its cases), in a
module light enough to import at every command's start."""

from __future__ import annotations

ENGAGEMENT_SPEED = 10.0  # rad/s: where compare's runs engage the bit
DURATION_S = 60.0  # compare's run length
BASELINES = ("stiff", "stiff_trim", "softtorque", "softspeed", "ztorque")
CONTROLLERS = (*BASELINES, "paper", "product")
SETPOINTS = (3.0, 3.5, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0)
CASE_NAMES = (
    "nominal",
    "wob0.7",
    "wob1.3",
    "len0.9",
    "len1.1",
    "len2",
    "len4",
    "tauhat0.9",
    "tauhat1.1",
    "estimate_off",
    "fric_flat",
    "fric_steep",
    "wob_step",
    "dist_paper",
    "dist_big",
    "noise",
    "inertia",
    "tlim",
)
