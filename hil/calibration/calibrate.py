"""``stickslip calibrate``: the well of a rig identified from its drilling log.

The steps, each reported: read the log (:mod:`~hil.calibration.drill_log`), clean it
(:mod:`~hil.calibration.cleaning`), identify the friction on its slip phases
(:mod:`~hil.calibration.friction_fit`), the string, BHA and top from the bit's equation of
motion (:mod:`~hil.calibration.string_fit`), refine Omega0 and the static friction on the
cycle statistics (:mod:`~hil.calibration.refine`), and replay the well beside the log
(:mod:`~hil.calibration.replay`).  What is identified depends on the channels:

============================================  =============================================
well keys                                     channels they need
============================================  =============================================
``bit.mu_static``, ``bit.mu_coulomb``,         ``bit_speed``, ``torque_on_bit`` (``wob`` to
``bit.stribeck_velocity_rad_s``,              scale the friction by the measured WOB)
``bit.viscous_damping_n_m_s``
``bit.weight_on_bit_n``                       ``wob``
``string.inertia_per_length_kg_m``,           ``bit_speed``, ``torque_on_bit``,
``string.polar_moment_m4``,                   ``surface_speed``, ``surface_torque``
``bha.inertia_kg_m2``
``string.top_damping_n_m_s``                  ``surface_speed``, ``surface_torque``
============================================  =============================================

The rest of the well is the prior's (``--well``): the length, the shear modulus, the bit's
radius, gamma_b, the axial model (9), which a torsional log does not see.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil.calibration.channels import ChannelMap, LogError
from hil.calibration.cleaning import DEFAULT_CUTOFF_HZ, CleanLog, clean
from hil.calibration.cycles import cycle_stats, relative_errors
from hil.calibration.drill_log import DrillLog, load_log
from hil.calibration.friction_fit import FrictionFit, NoFitError, fit_friction
from hil.calibration.refine import Refinement, refine
from hil.calibration.replay import omega0_of, replay_stats
from hil.calibration.string_fit import (
    LumpedFit,
    StringFit,
    TopFit,
    fit_lumped,
    fit_lumped_from_bit,
    fit_string,
    fit_top,
    spring_torque,
)
from rigkit.well import Well, well_value, with_keys

FRICTION_KEYS = (
    "bit.mu_static",
    "bit.mu_coulomb",
    "bit.stribeck_velocity_rad_s",
    "bit.viscous_damping_n_m_s",
)
STRING_KEYS = ("string.inertia_per_length_kg_m", "string.polar_moment_m4", "bha.inertia_kg_m2")
TOP_KEYS = ("string.top_damping_n_m_s",)
WOB_KEYS = ("bit.weight_on_bit_n",)
NEEDS = {
    **{k: ("bit_speed", "torque_on_bit") for k in FRICTION_KEYS},
    **{k: ("bit_speed", "torque_on_bit", "surface_speed", "surface_torque") for k in STRING_KEYS},
    **{k: ("surface_speed", "surface_torque") for k in TOP_KEYS},
    **{k: ("wob",) for k in WOB_KEYS},
}
IDENTIFIABLE = tuple(NEEDS)
# a lumped string's spring shows in the top's speed against the bit's (T' = k (v - z) - I_eq z'')
LUMPED_NEEDS = {
    k: ("bit_speed", "torque_on_bit", "surface_speed") for k in (*STRING_KEYS, *TOP_KEYS)
}
UNSEEN_BECAUSE = {
    "string.inertia_per_length_kg_m": "a lumped string shows only I_B + I L / 3; the log "
    "identifies bha.inertia_kg_m2 with the prior's I",
    "bha.inertia_kg_m2": "a log without downhole channels does not show the BHA's inertia "
    "(the bit's torque is rebuilt with the prior's)",
    "string.polar_moment_m4": "a lumped string's stiffness is what rebuilds the bit from the "
    "surface: a log without downhole channels does not show it",
}
HOLDOUT_SHARE = 0.3
GOOD_R2 = 0.8
GOOD_TOP_R2 = 0.8  # S = c_a (Omega0 - v) explains less: c_a is not seen
GOOD_PERIOD_PEAK = 0.10
GOOD_MEAN = 0.15


@dataclass(frozen=True)
class CalibrationRequest:
    """What the user asked: the log, how to read it and what to fit."""

    log_path: Path
    prior: Well
    maps: Sequence[ChannelMap] = ()
    fit_window: tuple[float, float] | None = None
    holdout_window: tuple[float, float] | None = None
    identify: Sequence[str] | None = None
    wob_scaling: bool | None = None  # None: when the log has a WOB
    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    seed: int = 0
    refine: str = "auto"  # auto: unless within the log's scatter; always; off


@dataclass
class Calibration:
    """Everything a calibration found, for the report."""

    request: CalibrationRequest
    log: DrillLog
    cleaned: CleanLog
    fit_window: tuple[float, float]
    holdout_window: tuple[float, float] | None
    identify: tuple[str, ...]
    direct: dict[str, float]
    well: Well
    omega0: float
    intervals: dict[str, tuple[float, float]]
    friction: FrictionFit | None
    string: StringFit | LumpedFit | None
    top: TopFit | None
    refinement: Refinement | None
    log_stats: dict[str, Any]
    replay_stats: dict[str, Any]
    replay: CleanLog
    steps: list[str] = field(default_factory=list)

    @property
    def stats_window(self) -> tuple[float, float]:
        return self.holdout_window or self.fit_window

    @property
    def errors(self) -> dict[str, float | None]:
        return relative_errors(self.replay_stats, self.log_stats)

    @property
    def identified(self) -> dict[str, float]:
        return {key: well_value(self.well, key) for key in self.identify}

    def verdict(self) -> str:
        reasons = []
        r2 = self.friction.r2_holdout if self.friction else None
        if self.friction is not None and (r2 is None or r2 < GOOD_R2):
            shown = "none" if r2 is None else f"{r2:.3f}"
            reasons.append(f"the held-out R^2 of the friction is {shown} (below {GOOD_R2})")
        errors = self.errors
        for key, bound in (
            ("period_s", GOOD_PERIOD_PEAK),
            ("peak_bit_speed_rad_s", GOOD_PERIOD_PEAK),
            ("mean_bit_speed_rad_s", GOOD_MEAN),
        ):
            error = errors.get(key)
            if error is None or abs(error) > bound:
                shown = "not measured" if error is None else f"{100 * error:+.1f} %"
                reasons.append(
                    f"the replay's {key} is {shown} off the log's (bound {100 * bound:g} %)"
                )
        return "good" if not reasons else "poor: " + "; ".join(reasons)


def refined_keys(identify: Sequence[str], string: object) -> tuple[str, ...]:
    """The well keys the refinement moves beside Omega0 (:mod:`~hil.calibration.refine`)."""
    keys = ["bit.mu_static"] if "bit.mu_static" in identify else []
    if isinstance(string, LumpedFit) and string.from_bit:
        keys += [k for k in ("string.polar_moment_m4", "string.top_damping_n_m_s") if k in identify]
    return tuple(keys)


def bit_from_surface(
    log: DrillLog, prior: Well, window: tuple[float, float], cutoff_hz: float
) -> tuple[DrillLog, CleanLog, dict[str, float], list[str]]:
    """A log without downhole channels, its bit rebuilt from the top
    (:mod:`~hil.calibration.surface_only`) with the prior's string, then (travelling waves)
    with the tau and Z of the surface echo that bit's stuck phases show; the echo's string
    keys, and the steps said."""
    from hil.calibration.string_fit import fit_echo, string_keys
    from hil.calibration.surface_only import reconstructed_log

    bridged = clean(log, cutoff_hz)  # the glitches go before they are seen twice, tau apart
    log = DrillLog(log.source, log.t, bridged.raw, log.unread)
    rebuilt = reconstructed_log(log, prior, cutoff_hz)
    cleaned = clean(rebuilt, cutoff_hz)
    said = [
        bridged.steps[0] + " (the surface channels, before the bit is rebuilt from them)",
        f"bit from the surface: rebuilt with the prior's string ({prior.string_model})",
    ]
    if prior.lumped:
        return rebuilt, cleaned, {}, said
    tau, impedance, r2 = fit_echo(cleaned, window, prior)
    if r2 is None:
        said.append("no surface echo (the bit never stuck long enough): the prior's tau and Z")
        return rebuilt, cleaned, {}, said
    echo = string_keys(tau, impedance, prior.bha_inertia_kg_m2, prior)
    del echo["bha.inertia_kg_m2"]
    string = with_keys(prior, echo)
    rebuilt = reconstructed_log(log, string, cutoff_hz)
    said.append(
        f"surface echo: tau {tau:.4g} s, Z {impedance:.4g} N m s (R^2 {r2:.4f}); the bit "
        "rebuilt with them and the prior's I_B"
    )
    return rebuilt, clean(rebuilt, cutoff_hz), echo, said


def parse_window(text: str, flag: str) -> tuple[float, float]:
    a, sep, b = text.partition(":")
    try:
        window = (float(a), float(b))
    except ValueError:
        raise LogError(f"{flag} {text!r}: expected A:B in seconds") from None
    if not sep or not all(np.isfinite(window)) or window[1] <= window[0]:
        raise LogError(f"{flag} {text!r}: expected A:B in seconds with A < B")
    return window


def _check_window(window: tuple[float, float], log: DrillLog, flag: str) -> None:
    t0, t1 = log.span
    if window[0] < t0 - 1e-9 or window[1] > t1 + 1e-9:
        raise LogError(
            f"{flag} {window[0]:g}:{window[1]:g} lies outside the log ({t0:g} to {t1:g} s)"
        )


def windows(
    request: CalibrationRequest, log: DrillLog
) -> tuple[tuple[float, float], tuple[float, float] | None]:
    """The fit and held-out windows: as given, or the log's first 70 % and the rest."""
    t0, t1 = log.span
    split = t0 + (1.0 - HOLDOUT_SHARE) * (t1 - t0)
    fit = request.fit_window or ((t0, split) if request.holdout_window is None else (t0, t1))
    holdout = request.holdout_window
    if request.fit_window is None and request.holdout_window is None:
        holdout = (split, t1)
    _check_window(fit, log, "--fit-window")
    if holdout is not None:
        _check_window(holdout, log, "--holdout-window")
        if request.fit_window is None:
            fit = (t0, holdout[0]) if holdout[0] - t0 >= t1 - holdout[1] else (holdout[1], t1)
        if holdout[0] < fit[1] and fit[0] < holdout[1]:
            raise LogError(
                f"--holdout-window {holdout[0]:g}:{holdout[1]:g} overlaps the fit window "
                f"{fit[0]:g}:{fit[1]:g}"
            )
    return fit, holdout


def chosen_keys(
    request: CalibrationRequest, log: DrillLog, unseen: tuple[str, ...] = ()
) -> tuple[str, ...]:
    """``--identify``'s keys (each checked against the channels), or every key the
    log's channels identify."""
    needs = {**NEEDS, **(LUMPED_NEEDS if request.prior.lumped else {})}
    if request.identify:
        for key in request.identify:
            if key in unseen:
                raise LogError(f"--identify {key}: {UNSEEN_BECAUSE[key]}")
            if key not in needs:
                raise LogError(
                    f"--identify {key}: not a key the log identifies "
                    f"(one of {', '.join(IDENTIFIABLE)})"
                )
            missing = [c for c in needs[key] if not log.has(c)]
            if missing:
                raise LogError(
                    f"--identify {key}: needs the channel {missing[0]}, which the log "
                    f"lacks{log.unread}"
                )
        return tuple(dict.fromkeys(request.identify))
    keys = tuple(k for k in IDENTIFIABLE if k not in unseen and all(log.has(c) for c in needs[k]))
    if not keys:
        raise LogError(
            f"{log.source}: its channels identify nothing (needs a bit speed and a torque on "
            f"bit, or the surface speed and torque){log.unread}"
        )
    return keys


def calibrate(
    request: CalibrationRequest, progress: Callable[[str], None] = lambda _: None
) -> Calibration:
    """Run every step; LogError (exit 2) or NoFitError (exit 1) before anything is made."""
    progress(f"reading {request.log_path}")
    log = load_log(request.log_path, request.maps)
    fit_window, holdout = windows(request, log)
    steps = [
        f"log: {log.t.size} samples at {log.rate_hz:.4g} Hz, "
        f"{log.span[1] - log.span[0]:.4g} s, channels {', '.join(log.channels)}"
    ]
    prior = request.prior
    surface_only = (
        not log.has("bit_speed") and log.has("surface_speed") and log.has("surface_torque")
    )
    unseen: tuple[str, ...] = ("string.inertia_per_length_kg_m",) if prior.lumped else ()
    echo: dict[str, float] = {}
    progress("cleaning: glitches, filter, stick/slip, stalls")
    if surface_only:
        progress("the bit from the surface (the string's own equations)")
        log, cleaned, echo, said = bit_from_surface(log, prior, fit_window, request.cutoff_hz)
        steps += said
        unseen += ("bha.inertia_kg_m2",) + (("string.polar_moment_m4",) if prior.lumped else ())
    else:
        cleaned = clean(log, request.cutoff_hz)
    steps += cleaned.steps
    identify = chosen_keys(request, log, unseen)
    if "bit_speed" not in log.channels:
        raise LogError(
            f"{log.source}: the log has no bit speed, and no surface speed and torque to "
            "rebuild it from"
        )
    if (
        cleaned.usable(fit_window).sum() < 10
        or not (~cleaned.stuck & cleaned.usable(fit_window)).any()
    ):
        raise NoFitError("the bit is stuck throughout the fit window: no slip phase to fit")
    values: dict[str, float] = {k: v for k, v in echo.items() if k in identify}
    intervals: dict[str, tuple[float, float]] = {}
    friction: FrictionFit | None = None
    string: StringFit | LumpedFit | None = None
    top: TopFit | None = None
    if any(k in identify for k in WOB_KEYS):
        wob = cleaned.raw["wob"][cleaned.usable(fit_window)]
        values["bit.weight_on_bit_n"] = float(np.mean(wob))
        intervals["bit.weight_on_bit_n"] = (
            float(np.percentile(wob, 2.5)),
            float(np.percentile(wob, 97.5)),
        )
    if any(k in identify for k in FRICTION_KEYS):
        scale = log.has("wob") if request.wob_scaling is None else request.wob_scaling
        if scale and not log.has("wob"):
            raise LogError("--wob-scaling on: the log has no wob channel")
        progress("friction on the slip phases (with bootstrap)")
        friction = fit_friction(cleaned, fit_window, holdout, prior, scale, request.seed)
        values.update({k: v for k, v in friction.law.well_keys(prior).items() if k in identify})
        intervals.update({k: v for k, v in friction.intervals.items() if k in identify})
        held = "none" if friction.r2_holdout is None else f"{friction.r2_holdout:.4f}"
        steps.append(
            f"friction: {friction.samples_fit} slip samples, "
            f"{'scaled by the measured WOB' if scale else 'at the prior WOB'}; "
            f"the torque read {1e3 * friction.torque_lag_s:.3g} ms after the bit speed; "
            f"R^2 {friction.r2_fit:.4f} on the fit, {held} held out"
        )
    torque_lag = friction.torque_lag_s if friction is not None else 0.0  # as the friction read it
    if not surface_only and any(k in identify for k in STRING_KEYS):
        progress("string and BHA from the bit's equation of motion")
        if not prior.lumped:
            string = fit_string(cleaned, fit_window, prior, request.seed)
        elif log.has("surface_torque"):
            string = fit_lumped(cleaned, fit_window, prior, request.seed)
        else:
            string = fit_lumped_from_bit(cleaned, fit_window, prior, request.seed, torque_lag)
        values.update({k: v for k, v in string.well_keys(prior).items() if k in identify})
        intervals.update({k: v for k, v in string.intervals.items() if k in identify})
        steps.append(f"string: {string.describe()}")
    omega0: float | None = None
    spring = None
    if isinstance(string, LumpedFit) and string.from_bit and log.has("surface_speed"):
        spring = spring_torque(cleaned, string, torque_lag)
    if log.has("surface_speed") and (log.has("surface_torque") or spring is not None):
        top = fit_top(cleaned, fit_window, spring)
        seen = top.r2 >= GOOD_TOP_R2
        if seen:
            omega0 = top.omega0_rad_s
            if "string.top_damping_n_m_s" in identify:
                values["string.top_damping_n_m_s"] = top.damping_n_m_s
        elif "string.top_damping_n_m_s" in identify:
            identify = tuple(k for k in identify if k != "string.top_damping_n_m_s")
        steps.append(
            f"top: c_a {top.damping_n_m_s:.4g} N m s, Omega0 {top.omega0_rad_s:.4g} rad/s "
            f"(R^2 {top.r2:.4f})"
            + (
                ""
                if seen
                else f": below {GOOD_TOP_R2}, the top's speed hardly moves with its torque "
                "(a stiff coupling); c_a kept from the prior, Omega0 from v + S / c_a"
            )
        )
    well = with_keys(prior, values)
    if omega0 is None:
        omega0 = omega0_of(cleaned, well, fit_window)
    direct = dict(values, omega0=omega0)
    refinement = None
    if request.refine != "off":
        progress("refinement on the cycle statistics")
        refinement = refine(
            cleaned,
            well,
            omega0,
            fit_window,
            refined_keys(identify, string),
            progress,
            always=request.refine == "always",
        )
        well, omega0 = refinement.well, refinement.omega0
        if refinement.evaluations == 1:
            steps.append(
                f"refinement: the direct fit's loss {refinement.loss_start:.4g} is within the "
                f"log's own scatter ({refinement.scatter:.4g}): kept as read off the log"
            )
        else:
            steps.append(
                f"refinement: loss {refinement.loss_start:.4g} -> {refinement.loss:.4g} in "
                f"{refinement.evaluations} replays (the log's scatter {refinement.scatter:.4g}; "
                f"Omega0 {omega0:.4g} rad/s, mu_sb {well.mu_static:.4g})"
            )
    progress("replay")
    window = holdout or fit_window
    log_stats = cycle_stats(cleaned, window)
    replayed, replay = replay_stats(cleaned, well, omega0, window)
    return Calibration(
        request,
        log,
        cleaned,
        fit_window,
        holdout,
        identify,
        direct,
        well,
        omega0,
        intervals,
        friction,
        string,
        top,
        refinement,
        log_stats,
        replayed,
        replay,
        steps,
    )
