"""The drawworks and its auto-driller: the weight on bit as a plant state.

The auto-driller pays out the line so that the hook load, and with it the weight on bit,
follows its setpoint W_c: a first-order loop with a rate limit,

    W' = clip((W_c - W) / T_dw, -r, r),        W in [min_wob_n, max_wob_n],

(``time_constant_s`` T_dw, ``rate_limit_n_s`` r).  The WOB enters the bit's friction (4)-(5)
through W_ob R_b, and the axial model (9) twice: through the torque on bit T(t) - T(t - 2 tau)
and through the rate of penetration, which follows the WOB above a threshold,

    ROP = ROP_0 max(W - W_th, 0) / (W_0 - W_th),     W_th = ``rop_threshold_fraction`` W_0,

W_0 and ROP_0 the well's weight on bit and rate of penetration: a step of WOB is a step of
the (9)'s forcing c_0 ROP, and excites the bit-bounce.  The steady penetration moves with
the ROP (y = -c_0 ROP / k_0 at rest), so the plant's axial trace is y about the steady
penetration of the ROP in force, y + c_0 (ROP - ROP_0) / k_0: the bounce, not the new
equilibrium (the same y as (9) without a drawworks).

The setpoint comes from the driller's own WOB until a :class:`~rigkit.wire.WobCommand`
arrives from the writer that holds the top drive's lease (the command gate checks it as it
checks a speed command); when that writer falls silent for the gateway's ``deadman_s``,
the setpoint goes back to the driller's, the last one the commands carried.  With
``enabled = false`` (the default) the WOB is the well's constant, as (4)-(5) have it.

``wob_log`` replays a log's WOB: a CSV whose columns ``t_s`` and ``wob_n`` (the project's
names; ``stickslip calibrate``'s ``replay.csv`` has them) give the driller's setpoint from
the run's start (held before its first and after its last sample); a writer's command
still takes over from it, and the writer's silence gives it back.  With a short
``time_constant_s`` and a high ``rate_limit_n_s`` the WOB is the log's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigkit.settings import Settings, require, setting
from rigkit.well import Well

MAX_WOB_N = 5e6


@dataclass(frozen=True)
class DrawworksSettings(Settings):
    """The plant's ``[drawworks]`` table."""

    SECTION = "drawworks"

    enabled: bool = setting(False, help="the WOB follows the auto-driller's setpoint")
    time_constant_s: float = setting(
        1.5, unit="s", gt=0.0, le=600.0, help="the auto-driller's WOB loop (first order)"
    )
    rate_limit_n_s: float = setting(
        20_000.0, unit="N/s", gt=0.0, le=1e7, help="the fastest the WOB can change"
    )
    min_wob_n: float = setting(
        5_000.0, unit="N", ge=0.0, le=MAX_WOB_N, help="the lowest WOB the drawworks holds"
    )
    max_wob_n: float = setting(
        300_000.0, unit="N", gt=0.0, le=MAX_WOB_N, help="the highest WOB the drawworks holds"
    )
    rop_threshold_fraction: float = setting(
        0.2, ge=0.0, lt=1.0, help="no penetration below this fraction of the well's WOB"
    )
    wob_log: str = setting(
        "", help="a CSV (t_s, wob_n) the driller's WOB setpoint follows; empty: the well's WOB"
    )

    def validate(self) -> None:
        if self.wob_log:
            require(self.enabled, "drawworks.wob_log: needs the drawworks (enabled = true)")
            wob_profile(self.wob_log)  # a file that cannot be read is refused here
        require(
            self.max_wob_n > self.min_wob_n,
            f"drawworks.max_wob_n: must be above drawworks.min_wob_n ({self.min_wob_n:g} N), "
            f"got {self.max_wob_n:g}",
        )

    def check_well(self, well: Well) -> None:
        """The well's WOB (the driller's, at the start) within the drawworks' range."""
        if not self.enabled:
            return
        w = well.weight_on_bit_n
        require(
            self.min_wob_n <= w <= self.max_wob_n,
            f"drawworks.max_wob_n: the well's weight on bit {w:g} N lies outside "
            f"[drawworks.min_wob_n, drawworks.max_wob_n] = [{self.min_wob_n:g}, "
            f"{self.max_wob_n:g}] N",
        )

    def holds(self, wob_n: float) -> bool:
        return self.min_wob_n <= wob_n <= self.max_wob_n


def wob_profile(path: str) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], WOB [N]) of a ``wob_log`` CSV; ``SettingsError`` naming the key and what is
    wrong with the file."""
    from rigkit.settings import SettingsError

    try:
        with open(path, encoding="utf-8") as handle:
            header = [name.strip() for name in handle.readline().split(",")]
            table = np.loadtxt(handle, delimiter=",", ndmin=2)
    except (OSError, ValueError) as exc:
        raise SettingsError(f"drawworks.wob_log: cannot read {path!r}: {exc}") from None
    missing = [name for name in ("t_s", "wob_n") if name not in header]
    if missing:
        raise SettingsError(f"drawworks.wob_log: {path!r} has no column {missing[0]}")
    t, wob = table[:, header.index("t_s")], table[:, header.index("wob_n")]
    if t.size < 2 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(wob))):
        raise SettingsError(f"drawworks.wob_log: {path!r} needs two finite rows at least")
    if np.any(np.diff(t) <= 0.0):
        raise SettingsError(f"drawworks.wob_log: {path!r}: t_s does not rise")
    return t - t[0], wob


class Drawworks:
    """The WOB state of the module's loop, advanced in steps of the plant's clock."""

    def __init__(self, settings: DrawworksSettings, well: Well):
        self.settings = settings
        self.nominal_wob = well.weight_on_bit_n
        self.nominal_rop = well.rate_of_penetration_m_s
        self.wob = well.weight_on_bit_n
        self.driller = well.weight_on_bit_n  # the driller's setpoint
        self.target = well.weight_on_bit_n  # the setpoint in force
        self.commanded = False  # a writer's command holds the setpoint
        self.profile = wob_profile(settings.wob_log) if settings.wob_log else None

    def follow_log(self, t_s: float) -> None:
        """The driller's setpoint at ``t_s`` from the run's start, from ``wob_log``; in force
        unless a writer's command holds the setpoint."""
        if self.profile is None:
            return
        s = self.settings
        wob = float(np.interp(t_s, *self.profile))
        self.driller = min(max(wob, s.min_wob_n), s.max_wob_n)
        if not self.commanded:
            self.target = self.driller

    def command(self, wob_n: float, driller_n: float) -> None:
        """A writer's admitted command (both within the range: the gate checked)."""
        self.target, self.driller, self.commanded = wob_n, driller_n, True

    def release(self) -> bool:
        """The writer fell silent: the setpoint back to the driller's; True if it was held."""
        held = self.commanded
        self.target, self.commanded = self.driller, False
        return held

    def jump(self, wob_n: float) -> None:
        """The rock took or gave weight at once (a change of formation): the WOB jumps,
        the loop brings it back to its setpoint."""
        s = self.settings
        self.wob = min(max(wob_n, s.min_wob_n), s.max_wob_n)

    def advance(self, dt: float) -> None:
        s = self.settings
        rate = (self.target - self.wob) / s.time_constant_s
        rate = min(max(rate, -s.rate_limit_n_s), s.rate_limit_n_s)
        step = rate * dt
        if abs(step) > abs(self.target - self.wob):  # dt beyond the time constant
            step = self.target - self.wob
        self.wob = min(max(self.wob + step, s.min_wob_n), s.max_wob_n)

    @property
    def rop(self) -> float:
        """The rate of penetration at the present WOB [m/s] (the module's law)."""
        threshold = self.settings.rop_threshold_fraction * self.nominal_wob
        return self.nominal_rop * max(self.wob - threshold, 0.0) / (self.nominal_wob - threshold)
