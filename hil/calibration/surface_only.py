"""The bit seen from the surface: a log with no downhole channel given its bit speed and
torque on bit from the string's top, through the string's own equations.

Travelling waves (:mod:`plant_emulator.kernel`): at the top the waves are
w_d = (v + S / Z) / 2 (down) and w_u = (v - S / Z) / 2 (up); the bit meets w_d tau later and
sends w_u up tau before the top sees it, so

    z(t) = w_d(t - tau) + w_u(t + tau),      T_s(t) = Z (w_d(t - tau) - w_u(t + tau)),

T_s the string's torque on the bit, and the torque on bit T = T_s - I_B z'.  A lumped
string carries S as its spring's torque: theta = S / k, z = v - S' / k, T = S - I_eq z'.
The reconstruction looks tau into the log's future: its last tau is left out.  z' is taken
from the reconstruction low-passed as every channel is (:func:`~hil.calibration.cleaning.lowpass`).
"""

from __future__ import annotations

import numpy as np

from hil.calibration.cleaning import lowpass
from hil.calibration.drill_log import DrillLog
from plant_emulator.stepper import lumped_inertia
from rigkit.well import Well

BIT_CHANNELS = ("bit_speed", "torque_on_bit")


def reconstructed_log(log: DrillLog, well: Well, cutoff_hz: float) -> DrillLog:
    """``log`` with ``bit_speed`` and ``torque_on_bit`` made from its surface channels as
    ``well``'s string passes them (NaN where the reconstruction would need samples the log
    does not have)."""
    t = log.t
    v = log.channels["surface_speed"]
    s = log.channels["surface_torque"]
    fs = log.rate_hz
    if well.lumped:
        stiffness = well.shear_modulus_pa * well.polar_moment_m4 / well.length_m
        smooth = lowpass({"s": s}, fs, cutoff_hz)["s"]
        z = v - np.gradient(smooth, t) / stiffness
        string_torque, inertia = s, lumped_inertia(well)
    else:
        c = well.constants()
        down = 0.5 * (v + s / c.impedance)
        up = 0.5 * (v - s / c.impedance)
        arriving = np.interp(t - c.tau, t, down, left=np.nan)
        leaving = np.interp(t + c.tau, t, up, right=np.nan)
        z = arriving + leaving
        string_torque, inertia = c.impedance * (arriving - leaving), well.bha_inertia_kg_m2
    known = np.isfinite(z)
    filled = np.where(known, z, 0.0)
    zdot = np.gradient(lowpass({"z": filled}, fs, cutoff_hz)["z"], t)
    torque = np.where(known, string_torque - inertia * zdot, np.nan)
    keep = known & np.isfinite(torque)
    channels = {name: values[keep] for name, values in log.channels.items()}
    channels["bit_speed"] = z[keep]
    channels["torque_on_bit"] = torque[keep]
    return DrillLog(f"{log.source} (the bit from the surface)", t[keep], channels, log.unread)
