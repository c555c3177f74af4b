"""``[expect]``: what a scenario's run must show, read by every test of the library.

Each key is one promise about the run's summary (the shape ``hil run`` writes:
the metrics over the last half, ``controller`` and ``plant`` statistics, ``segments``);
keys left out promise nothing.  :meth:`Expectation.failures` says which promises a run
broke, so the offline library test and the HIL one check the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rigkit.settings import MAX_SPEED_RAD_S, Settings, setting

MIN_REFUSED = 10  # a refusal reason promised is counted at least this often


@dataclass(frozen=True)
class Expectation(Settings):
    """What the run must show; each key left out promises nothing."""

    SECTION = "expect"

    stick_slip: bool | None = setting(
        None, help="the bit is stuck for at least 1 % of the last half (true) or never (false)"
    )
    bit_speed_mean_rad_s: float | None = setting(
        None, unit="rad/s", ge=0.0, le=MAX_SPEED_RAD_S, help="the bit's mean over the last half"
    )
    within: float = setting(
        0.01, gt=0.0, le=1.0, help="relative tolerance of the mean, and of every segment's"
    )
    segments_hold: bool = setting(
        False, help="every engaged segment stick-free, its mean within `within` of its request"
    )
    stuck_after_formation_s: float | None = setting(
        None,
        unit="s",
        ge=0.0,
        le=3600.0,
        help="each segment a change of formation opens: the bit stuck at most this long, "
        "and stick-free over its last half",
    )
    clock_offset_s: float | None = setting(
        None, unit="s", ge=-3600.0, le=3600.0, help="the tool clock's offset estimate"
    )
    clock_within_s: float = setting(
        0.005, unit="s", gt=0.0, le=60.0, help="tolerance of the offset estimate"
    )
    refused: list[str] = setting(
        help=f"refusal reasons the controller counts at least {MIN_REFUSED} times each",
        factory=list,
    )
    never_engages: str | None = setting(
        None, help="feedback never engages, and the controller's one start-up report says this"
    )

    def failures(self, summary: dict[str, Any]) -> list[str]:
        """The promises ``summary`` breaks, each said in a line (none: the run kept them)."""
        out = []
        mean = summary.get("bit_speed_mean")
        if self.stick_slip is not None and summary.get("stick_slip") is not self.stick_slip:
            out.append(f"stick_slip {summary.get('stick_slip')}, expected {self.stick_slip}")
        target = self.bit_speed_mean_rad_s
        if target is not None and not (
            mean is not None and abs(mean - target) <= self.within * target
        ):
            out.append(f"bit_speed_mean {mean}, expected {target} within {self.within:.1%}")
        if self.segments_hold:
            for segment in summary.get("segments", []):
                if not segment["engaged"]:
                    continue
                request, seg_mean = segment["setpoint"], segment["bit_speed_mean"]
                if segment["stick_slip"] or abs(seg_mean - request) > self.within * request:
                    out.append(f"segment at {segment['start_s']:g} s: {seg_mean} for {request}")
        if self.stuck_after_formation_s is not None:
            opened = [g for g in summary.get("segments", []) if g.get("opened_by") == "formation"]
            if not opened:
                out.append("no segment opened by a change of formation")
            for segment in opened:
                stuck = segment["stuck_s"]
                if stuck > self.stuck_after_formation_s or segment["stick_slip"]:
                    out.append(
                        f"formation at {segment['start_s']:g} s: stuck {stuck:.2f} s "
                        f"(at most {self.stuck_after_formation_s:g}), stick-slip "
                        f"{segment['stick_slip']}"
                    )
        if self.clock_offset_s is not None:
            estimate = summary.get("mwd_clock_offset_estimate_s")
            if estimate is None or abs(estimate - self.clock_offset_s) > self.clock_within_s:
                out.append(f"clock offset {estimate}, expected {self.clock_offset_s}")
        controller = summary.get("controller", {})
        for reason in self.refused:
            count = controller.get("rejected", {}).get(reason, 0)
            if count < MIN_REFUSED:
                out.append(f"refused {reason} {count} times, expected at least {MIN_REFUSED}")
        if self.never_engages is not None:
            if controller.get("sources", {}).get("feedback", 0) != 0:
                out.append("feedback engaged")
            report = controller.get("startup_report") or ""
            if self.never_engages not in report:
                out.append(f"start-up report {report!r} does not say {self.never_engages!r}")
        return out
