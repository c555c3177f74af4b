"""One control period, without I/O: validate measurements, evaluate the law, apply safety.

The service feeds :meth:`ControllerCore.ingest` with every decoded measurement and calls
:meth:`ControllerCore.tick` once per period with the clock's time.  The command pipeline:

1. z, z' at t - tau + lead from the delay line (``lead`` compensates the actuator's
   hold of the command over the next period);
2. the law: ``paper`` is (26) literally, Omega = Omega0 + K0 z' + K1 (z - Omega0);
   ``product`` tracks the requested bit speed z_ref with no steady-state error,
   Omega = I + K0 z' + K1 (z - z_ref), I' = K_i (z_ref - z), and never holds the bit
   stuck: while z <= stick_threshold the command stays at or above the stall-guard speed
   (above W_ob R_b mu_sb / c_a the string torque must eventually break the bit free);
3. a short gap around t - tau while samples still arrive -> hold the command; stale
   data (none accepted for ``stale_timeout_s``) or latency above tau beyond the
   extrapolation horizon -> the operator's fallback speed, recorded as an event; feedback
   resumes, bumplessly, once the delay line covers t - tau again;
4. saturation to [min_speed, max_speed] and the acceleration limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from controller.config import LawSettings, SafetySettings
from controller.delay_line import EXTRAPOLATED, GAP, INTERPOLATED, DelayLine
from controller.law import DelayedFeedbackGains, delayed_feedback
from controller.process.stats import DurationHistogram
from controller.wire import CommandSource

REJECT_REASONS = ("non_finite", "out_of_range", "too_old", "future", "duplicate", "tool_fault")


@dataclass
class TickResult:
    t_ns: int
    command: float
    u: float
    z_delayed: float
    zdot_delayed: float
    source: int
    events: list[str] = field(default_factory=list)


class ControllerCore:
    def __init__(
        self,
        law: LawSettings,
        safety: SafetySettings,
        period_s: float,
        initial_speed: float | None = None,
    ):
        self.law = law
        self.safety = safety
        self.period_s = period_s
        self.gains = DelayedFeedbackGains(law.k0, law.k1)
        self.tau_ns = round(law.tau * 1e9)
        lead = law.actuation_lead_s if law.actuation_lead_s >= 0 else 0.5 * period_s
        self.lead_ns = round(lead * 1e9)
        self.fallback_target = safety.fallback_speed if safety.fallback_speed >= 0 else law.setpoint
        self.delay_line = DelayLine(
            horizon_s=2.0 * law.tau + 1.0,
            window_s=law.derivative_window_s,
            max_extrapolation_s=safety.max_extrapolation_s,
        )
        start = self.fallback_target if initial_speed is None else initial_speed
        self.command = self._saturate(start)
        self.integrator = self.command
        self.engaged = False
        self.fell_back = False
        self.stuck = False
        self.stall_guard = False
        self.last_accept_ns: int | None = None
        self.accepted = 0
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)
        self.source_counts = dict.fromkeys(CommandSource.NAMES.values(), 0)
        self.latency = DurationHistogram(resolution_s=1e-5, limit_s=5.0)
        self.last_tick_ns: int | None = None

    def set_initial_speed(self, speed: float) -> None:
        """Before feedback engages, hold the top drive where it is (bumpless start)."""
        if not self.engaged and math.isfinite(speed):
            self.command = self._saturate(speed)
            self.integrator = self.command

    def reject(self, reason: str) -> None:
        self.rejected[reason] += 1

    def ingest(self, t_sample_ns: int, bit_speed: float, arrival_ns: int) -> bool:
        """Validate one bit-speed sample and put it in the delay line; False if rejected."""
        s = self.safety
        if not math.isfinite(bit_speed):
            self.reject("non_finite")
            return False
        if not s.bit_speed_min <= bit_speed <= s.bit_speed_max:
            self.reject("out_of_range")
            return False
        if t_sample_ns > arrival_ns + int(s.future_tolerance_s * 1e9):
            self.reject("future")
            return False
        if arrival_ns - t_sample_ns > self.delay_line.horizon_ns:
            self.reject("too_old")
            return False
        if not self.delay_line.push(t_sample_ns, bit_speed):
            self.reject("duplicate")
            return False
        self.accepted += 1
        self.last_accept_ns = arrival_ns
        self.latency.add((arrival_ns - t_sample_ns) * 1e-9)
        return True

    def _fallback_speed(self) -> float:
        """The operator's speed: configured, else Omega0 (paper) or the integrator (product).

        In product mode the integrator holds the top-drive speed that kept the bit at the
        requested speed: the operator's setpoint expressed as a top-drive speed.
        """
        if self.safety.fallback_speed >= 0:
            return self.safety.fallback_speed
        if self.law.mode == "paper":
            return self.law.setpoint
        return self._saturate(self.integrator)

    def _saturate(self, omega: float) -> float:
        return min(max(omega, self.safety.min_speed), self.safety.max_speed)

    def _rate_limit(self, target: float, dt: float) -> float:
        step = self.safety.max_acceleration * dt
        return min(max(target, self.command - step), self.command + step)

    def tick(self, now_ns: int) -> TickResult:
        dt = (
            self.period_s
            if self.last_tick_ns is None
            else max((now_ns - self.last_tick_ns) * 1e-9, 0.0)
        )
        self.last_tick_ns = now_ns
        events: list[str] = []
        value = self.delay_line.evaluate(now_ns - self.tau_ns + self.lead_ns)
        stale = self.last_accept_ns is None or (
            now_ns - self.last_accept_ns > self.safety.stale_timeout_s * 1e9
        )
        usable = value.kind == INTERPOLATED or (value.kind == EXTRAPOLATED and not stale)
        u = 0.0
        if not usable and self.engaged and not stale and value.reason == GAP:
            source, target = CommandSource.HOLD, self.command  # a short gap: hold
        elif not usable:
            if self.engaged:
                reason = (
                    f"stale data, nothing accepted for {self.safety.stale_timeout_s:g} s"
                    if stale
                    else "no sample after t - tau (link silent, or latency above tau)"
                )
                self.fallback_target = self._fallback_speed()
                events.append(f"fallback to {self.fallback_target:g} rad/s: {reason}")
                self.engaged = False
                self.fell_back = True
            source = CommandSource.FALLBACK if self.fell_back else CommandSource.STARTUP
            target = self.fallback_target if self.fell_back else self.command
        else:
            u = delayed_feedback(self.gains, value.z, value.zdot, self.law.setpoint)
            if not self.engaged:
                events.append("feedback recovered" if self.fell_back else "feedback engaged")
                self.engaged = True
                self.integrator = self.command - u  # bumpless: the first target is the command
            source = (
                CommandSource.FEEDBACK if value.kind == INTERPOLATED else CommandSource.EXTRAPOLATED
            )
            target = self._law_target(value.z, u, dt, events)
            if self.stall_guard:
                source = CommandSource.STALL_GUARD
            self._track_stick(value.z, events)
        command = self._rate_limit(self._saturate(target), dt)
        self.command = command
        self.source_counts[CommandSource.NAMES[source]] += 1
        return TickResult(now_ns, command, u, value.z, value.zdot, source, events)

    def _law_target(self, z: float, u: float, dt: float, events: list[str]) -> float:
        law = self.law
        if law.mode == "paper":
            return law.setpoint + u
        target = self.integrator + u
        saturated = not (self.safety.min_speed < target < self.safety.max_speed)
        if not saturated:
            self.integrator += law.integral_gain * (law.setpoint - z) * dt
        guard = z <= law.stick_threshold and target < law.stall_guard_speed
        if guard and not self.stall_guard:
            events.append(f"stall guard: bit stuck, holding >= {law.stall_guard_speed:g} rad/s")
        self.stall_guard = guard
        if guard:
            self.integrator = max(self.integrator, law.stall_guard_speed - u)
            return law.stall_guard_speed
        return target

    def _track_stick(self, z: float, events: list[str]) -> None:
        stuck = z <= self.law.stick_threshold
        if stuck and not self.stuck:
            events.append("stick detected")
        elif self.stuck and not stuck:
            events.append("bit slipping again")
        self.stuck = stuck

    def counters(self) -> dict[str, object]:
        return {
            "accepted": self.accepted,
            "rejected": dict(self.rejected),
            "rejected_total": sum(self.rejected.values()),
            "sources": dict(self.source_counts),
            "latency_ms": self.latency.summary(),
        }
