"""One control period, without I/O: the delay line, the law and safety, composed.

The runtime feeds :meth:`ControllerCore.ingest` with every decoded bit-speed sample and
:meth:`ControllerCore.observe_surface` with every surface sample, and calls
:meth:`ControllerCore.tick` once per period with the clock's time.  Per tick:

1. z, z' at t - tau + lead from the delay line (``lead`` compensates the actuator's
   hold of the command over the next period);
2. the fallback policy (:mod:`controller.safety`) decides who commands: the law, a hold,
   the fallback speed or start-up;
3. the law (:mod:`controller.laws`, chosen by name) turns the delayed bit speed and the
   surface signals into a target; on (re)engagement it starts bumplessly from the
   command in force;
4. the command limiter (finite, saturated, rate-limited) makes every target, whatever
   its source, the command that is published.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field, replace

from controller.delay_line import INTERPOLATED, LATE, UNAVAILABLE, DelayedValue, DelayLine
from controller.floor import FrictionEstimate, approach_share, stick_slip_floor, told_friction
from controller.friction_map import FrictionMap
from controller.laws import LawInputs
from controller.laws.settings import LawSettings
from controller.observer import SurfaceObserver
from controller.operator import OperatorAction, OperatorSettings, refusal
from controller.safety import (
    IMPLAUSIBLE,
    MWD_DISTRUSTED,
    MWD_IMPLAUSIBLE,
    MWD_JUMPS,
    MWD_STUCK,
    REJECT_REASONS,
    SURFACE_SILENT,
    CommandLimiter,
    Decision,
    FallbackPolicy,
    JumpFlood,
    MeasurementGate,
    SafetySettings,
    StuckSignal,
)
from rigkit.events import Event, EventKind
from rigkit.process.stats import LATENCY_HISTOGRAM, DurationHistogram
from rigkit.well import Well
from rigkit.wire import MWD_STATUS_OK, TOP_DRIVE_RANGE, CommandSource

__all__ = ["REJECT_REASONS", "ControllerCore", "TickResult"]

FUSION_HORIZON_S = 40.0  # fused: the observer remembers this long (mud-pulse latency)
FUSION_STEADY = 0.02  # the observed range around an MWD sample, relative, to use it
STARTUP_REPORT_S = 5.0  # a start-up that has not engaged feedback by then says why, once
STUCK_AFTER_S = 2.0  # an MWD value repeated this long while the surface moves is stuck
STUCK_MIN_SAMPLES = 20


@dataclass
class TickResult:
    t_ns: int
    command: float
    u: float
    z_delayed: float
    zdot_delayed: float
    source: int
    events: list[str] = field(default_factory=list)
    published: bool = True
    z_t_ns: int = 0  # the instant z_delayed describes (t - tau + lead, or earlier)


def steady_level(
    observer: SurfaceObserver, t_ns: int, reach_ns: int, scale: float | None = None
) -> float | None:
    """The observed bit speed around ``t_ns`` where it was steady over ``reach_ns`` either
    side (its range within ``FUSION_STEADY`` of ``max(|scale|, 1)``, ``scale`` the level
    itself by default), else None.  There an MWD sample's exact instant does not matter."""
    lo, hi, count = observer.line.span(t_ns - reach_ns, t_ns + reach_ns)
    level = 0.5 * (lo + hi)
    if count < 3 or hi - lo > FUSION_STEADY * max(abs(level if scale is None else scale), 1.0):
        return None
    return level


PLAUSIBILITY_REACH_S = 0.25  # the observed bit must be steady this long either side
PLAUSIBILITY_WINDOW_S = 2.0  # suspect while a fifth of the checks in this window failed
PLAUSIBILITY_MIN_CHECKS = 20  # and there were this many (one odd sample is no verdict)


class PlausibilityCheck:
    """MWD samples against the surface observer's bit speed (the wave-matched estimate of
    :mod:`controller.observer`): where the observed bit is steady over
    ``PLAUSIBILITY_REACH_S`` either side of a sample, the sample must lie within
    ``tolerance`` of it (a sample whose reach the observer's history does not cover, at
    its start, is not judged).  The MWD is suspect while a fifth of the last
    ``PLAUSIBILITY_WINDOW_S`` of checks failed, of at least ``PLAUSIBILITY_MIN_CHECKS``
    (a tool slower than 10 Hz is not judged; while fewer, after a gap in the surface
    signals or a stretch of stick-slip, the last verdict stands, so a distrusted MWD is not
    believed again before enough checks clear it): forged frames mixed into a real stream,
    or a tool that reports a bit turning that the string's top says is stuck; and while
    the mean difference of the checks within ``tolerance`` is beyond ``bias`` (0: not
    judged): a shadow
    stream a little above or below the real one, each sample within ``tolerance``, or a
    tool whose calibration drifted.  During stick-slip the observed bit is not steady
    and nothing is judged."""

    def __init__(self, observer: SurfaceObserver, tolerance: float, bias: float = 0.0):
        self.observer = observer
        self.tolerance = tolerance
        self.bias = bias
        self._due: deque[tuple[int, float]] = deque(maxlen=10_000)
        self._checks: deque[tuple[int, bool, float]] = deque()
        self._bad_in_window = 0
        self._sum_in_window = 0.0
        self.checked = 0
        self.failed = 0
        self.verdict = False  # suspect, as last judged on enough checks

    def add(self, t_ns: int, z: float) -> None:
        self._due.append((t_ns, z))

    def _judge_due(self) -> None:
        reach = int(PLAUSIBILITY_REACH_S * 1e9)
        newest = self.observer.newest_ns
        oldest = self.observer.line.oldest_ns
        while self._due and newest is not None and newest >= self._due[0][0] + reach:
            t_ns, z = self._due.popleft()
            if oldest is None or oldest > t_ns - reach:
                continue  # the observer's start: what it saw does not cover the reach yet
            level = steady_level(self.observer, t_ns, reach)
            if level is None:
                continue
            bad = abs(z - level) > self.tolerance
            kept = 0.0 if bad else z - level  # the mean is of the checks within the band
            self._checks.append((t_ns, bad, kept))
            self._bad_in_window += bad
            self._sum_in_window += kept
            self.checked += 1
            self.failed += bad

    def suspect(self) -> bool:
        self._judge_due()
        if not self._checks:
            return False
        horizon = self._checks[-1][0] - int(PLAUSIBILITY_WINDOW_S * 1e9)
        while self._checks and self._checks[0][0] < horizon:
            _, bad, kept = self._checks.popleft()
            self._bad_in_window -= bad
            self._sum_in_window -= kept
        n = len(self._checks)
        if n < PLAUSIBILITY_MIN_CHECKS:
            return self.verdict  # too few checks for a new one: the last stands
        biased = self.bias > 0.0 and abs(self.mean_difference()) > self.bias
        self.verdict = self._bad_in_window >= 0.2 * n or biased
        return self.verdict

    def mean_difference(self) -> float:
        """The MWD minus the observed bit, on average over the window's checks within the
        tolerance (those beyond it count in the fraction rule, and would keep a mean of a
        transient's few wild ones high long after it)."""
        good = len(self._checks) - self._bad_in_window
        return self._sum_in_window / good if good > 0 else 0.0

    def counts(self) -> dict[str, int]:
        return {"checked": self.checked, "failed": self.failed}


class ControllerCore:
    def __init__(
        self,
        law: LawSettings,
        safety: SafetySettings,
        period_s: float,
        initial_speed: float | None = None,
        silent_until_heard: bool = False,
        well: Well | None = None,
        operator: OperatorSettings | None = None,
    ):
        self.settings = law
        self.safety = safety
        self.period_s = period_s
        self.well = well
        self.law = law.build(safety, well)
        self.operator = operator or OperatorSettings()
        self.setpoint_target = law.setpoint  # the operator's request
        self.request_floor = 0.0  # no lower request is given the law ([wob] command)
        told = self.law.context.well
        self.weight_on_bit = told.weight_on_bit_n  # as the rig reads it (the told well's)
        self._wob_history: deque[tuple[int, float]] = deque(maxlen=4096)  # (t_ns, WOB)
        self.impedance = told.constants().impedance  # zeta of the told well (every law's)
        self.friction_map = FrictionMap(
            told_friction(told), self.impedance, told.bha_inertia_kg_m2, safety.max_speed
        )
        self.disengaged = False  # handed back: the drive at the operator's speed
        self.disengaged_target = 0.0
        self.state = "engaging"
        self.state_reason = "starting"
        self.observer: SurfaceObserver | None = None
        if law.sensing != "mwd":
            self.observer = SurfaceObserver(
                law.observer_impedance(self.law.context.well),
                law.tau,
                law.derivative_window_s,
                horizon_s=max(2.0 * law.tau + 1.0, FUSION_HORIZON_S),
                smoothing_s=law.observer_smoothing_s,
            )
        self.plausibility: PlausibilityCheck | None = None
        if law.sensing == "mwd" and safety.mwd_plausibility_rad_s > 0:
            # the same observer, only to check the MWD against the surface signals
            self.plausibility = PlausibilityCheck(
                SurfaceObserver(
                    law.observer_impedance(self.law.context.well),
                    law.tau,
                    law.derivative_window_s,
                    horizon_s=2.0 * law.tau + 1.0 + PLAUSIBILITY_REACH_S,
                    smoothing_s=law.observer_smoothing_s,
                ),
                safety.mwd_plausibility_rad_s,
                safety.mwd_bias_rad_s,
            )
        self.bias = 0.0  # fused: MWD minus observer, low-passed
        self.bias_samples = 0
        self.fusion_outliers = 0
        self._to_fuse: deque[tuple[int, float]] = deque(maxlen=10_000)
        self._last_bias_ns: int | None = None
        self.distrusted = ""  # why the MWD is not believed (MWD_DISTRUSTED), or ""
        self.said_distrust = ""  # the distrust the last sensing event named
        self.surface_sensing_ticks = 0  # periods fed back from surface sensing instead
        self.stuck_mwd = StuckSignal(STUCK_AFTER_S, STUCK_MIN_SAMPLES)
        self.jump_flood = JumpFlood()
        self.tau_ns = round(law.tau * 1e9)
        lead = law.actuation_lead_s if law.actuation_lead_s >= 0 else 0.5 * period_s
        self.lead_ns = round(lead * 1e9)
        self.delay_line = DelayLine(
            horizon_s=2.0 * law.tau + 1.0,
            window_s=law.derivative_window_s,
            max_extrapolation_s=safety.max_extrapolation_s,
        )
        # fused: the MWD only corrects the observer's bias, however late (mud pulse)
        horizon = self.delay_line.horizon_ns
        if law.sensing == "fused":
            horizon = max(horizon, int(FUSION_HORIZON_S * 1e9))
        self.gate = MeasurementGate(safety, horizon)
        self.policy = FallbackPolicy(safety, silent_until_heard)
        self.fallback_target = safety.fallback_speed if safety.fallback_speed >= 0 else law.setpoint
        start = self.fallback_target if initial_speed is None else initial_speed
        self.limiter = CommandLimiter(safety, start)
        self.law.hold(self.limiter.command)
        self.top_drive_speed: float | None = None
        self.surface_speed = math.nan
        self.surface_torque = math.nan
        self.last_surface_ns: int | None = None
        self.stuck = False
        self.startup_s = 0.0  # time spent waiting to engage feedback, before any fallback
        self.startup_reported = False
        self.startup_report = ""  # what the slow start's one event said
        self.standby = False  # another writer holds the top drive: hold where it is
        self.implausible_surface = 0
        self.source_counts = dict.fromkeys(CommandSource.NAMES.values(), 0)
        self.latency = DurationHistogram(*LATENCY_HISTOGRAM)
        self.last_tick_ns: int | None = None

    @property
    def command(self) -> float:
        return self.limiter.command

    @property
    def setpoint(self) -> float:
        """The request the law works to now (on its way to ``setpoint_target``)."""
        return self.law.context.setpoint

    @property
    def engaged(self) -> bool:
        return self.policy.engaged

    @property
    def accepted(self) -> int:
        return self.gate.accepted

    @property
    def rejected(self) -> dict[str, int]:
        return self.gate.rejected

    def observe_surface(
        self, top_drive_speed: float, surface_speed: float, torque: float, at_ns: int | None = None
    ) -> None:
        """A surface sample (the top drive's speed, the string-top speed and torque),
        taken in at ``at_ns`` on the controller's clock."""
        if not all(math.isfinite(v) for v in (top_drive_speed, surface_speed, torque)):
            return
        if not TOP_DRIVE_RANGE[0] <= top_drive_speed <= TOP_DRIVE_RANGE[1]:
            self.implausible_surface += 1
            return
        if at_ns is not None:
            self.last_surface_ns = at_ns
            if self.observer is not None:
                self.observer.push(at_ns, surface_speed, torque)
            if self.plausibility is not None:
                self.plausibility.observer.push(at_ns, surface_speed, torque)
        self.top_drive_speed = top_drive_speed
        self.surface_speed, self.surface_torque = surface_speed, torque
        self.limiter.measured(top_drive_speed)
        if not self.policy.engaged:
            self.law.hold(self.limiter.saturate(top_drive_speed))

    def set_initial_speed(self, speed: float) -> None:
        """The top drive's speed before any measurement: held until feedback engages."""
        self.limiter.command = self.limiter.saturate(speed)
        self.law.hold(self.limiter.command)
        self.top_drive_speed = speed

    def reject(self, reason: str) -> None:
        self.gate.reject(reason)

    def ingest(
        self, t_sample_ns: int, bit_speed: float, arrival_ns: int, status: int = MWD_STATUS_OK
    ) -> bool:
        """Check one bit-speed sample and put it in the delay line; False if refused."""
        reason = self.gate.refusal(t_sample_ns, bit_speed, arrival_ns, status)
        fused = self.settings.sensing == "fused"  # the samples correct the observer only
        if reason is None and not fused and not self.delay_line.push(t_sample_ns, bit_speed):
            reason = "duplicate"
        if reason is not None:
            self.gate.reject(reason)
            if reason == "implausible_jump":
                self.jump_flood.add(arrival_ns)
            return False
        self.gate.accept(arrival_ns, t_sample_ns, bit_speed)
        self.latency.add((arrival_ns - t_sample_ns) * 1e-9)
        self.stuck_mwd.observe(
            t_sample_ns, bit_speed, self.surface_speed, self.settings.stick_threshold
        )
        if fused and not self.stuck_mwd.stuck:
            self._to_fuse.append((t_sample_ns, bit_speed))
            self._fuse_due()
        if self.plausibility is not None:
            self.plausibility.add(t_sample_ns, bit_speed)
        return True

    def _fuse_due(self) -> None:
        """Fuse the MWD samples whose surroundings the observer now covers."""
        assert self.observer is not None
        reach = int(self.settings.fusion_window_s * 1e9)
        newest = self.observer.newest_ns
        while self._to_fuse and newest is not None and newest >= self._to_fuse[0][0] + reach:
            self._fuse(*self._to_fuse.popleft())

    def _fuse(self, t_sample_ns: int, bit_speed: float) -> None:
        """Move the observer's bias towards what this MWD sample says (a first-order
        complementary filter of time constant ``fusion_time_s`` on the residual)."""
        assert self.observer is not None
        # only where the observed bit was steady over the clock's uncertainty either side
        reach = int(self.settings.fusion_window_s * 1e9)
        level = steady_level(self.observer, t_sample_ns, reach, scale=bit_speed)
        if level is None:
            return
        residual = bit_speed - level
        if abs(residual) > self.settings.fusion_max_bias_rad_s:
            self.fusion_outliers += 1  # a transient sample mapped onto a steady stretch
            return
        spacing = (
            self.settings.fusion_time_s
            if self._last_bias_ns is None
            else max(t_sample_ns - self._last_bias_ns, 0) * 1e-9
        )
        self._last_bias_ns = max(t_sample_ns, self._last_bias_ns or t_sample_ns)
        gain = 1.0 - math.exp(-spacing / self.settings.fusion_time_s)
        self.bias += gain * (residual - self.bias)
        self.bias_samples += 1

    def _fallback_speed(self) -> float:
        """The operator's speed: configured, else the law's (Omega0 for ``paper``, the
        integrator's top-drive speed for ``product``: the setpoint as a top-drive speed)."""
        if self.safety.fallback_speed >= 0:
            return self.safety.fallback_speed
        return self.limiter.saturate(self.law.fallback_speed())

    def tick(self, now_ns: int) -> TickResult:
        dt = self.since_last_tick_s(now_ns)
        self.last_tick_ns = now_ns
        if self._to_fuse:
            self._fuse_due()
        value, stale = self._law_inputs(now_ns)
        self._ramp_setpoint(dt)
        if self.disengaged:
            self.policy.engaged = False  # engages again bumplessly when asked to
            decision = Decision(CommandSource.DISENGAGED)
        elif self.standby:
            self.policy.engaged = False  # engages again, bumplessly, once the drive is ours
            decision = Decision(CommandSource.STARTUP)
        else:
            decision = self.policy.decide(value, stale)
        events = decision.events
        self._say_sensing(decision.feedback, events)
        if decision.source == CommandSource.STARTUP and not self.standby:
            self._report_slow_start(value, dt, events)
        u = 0.0
        target = self.command
        source = decision.source
        if decision.feedback:
            x = LawInputs(value.z, value.zdot, self.surface_speed, self.surface_torque, dt)
            if decision.engage:
                self.law.start(self.command, x)
            step = self.law.step(x)
            self.friction_map.add(
                value.z,
                value.zdot,
                self.surface_speed,
                self.surface_torque,
                self._weight_on_bit_at(self._instant_of(value, now_ns)),
                dt,
            )
            target, u = step.target, step.u
            events.extend(step.events)
            if step.guarded:
                source = CommandSource.STALL_GUARD
            self._track_stick(value.z, events)
            if not math.isfinite(target):
                decision = self.policy.lose_feedback(
                    "the law gave a non-finite command (latched)", latch=True
                )
                source, u = decision.source, 0.0
        if decision.fell_back:
            self.fallback_target = self._fallback_speed()
            events.append(
                Event(
                    f"fallback to {self.fallback_target:g} rad/s: {decision.fell_back}",
                    EventKind.FALLBACK,
                )
            )
        if source == CommandSource.FALLBACK:
            target = self.fallback_target
        elif source == CommandSource.DISENGAGED:
            target = self.disengaged_target
        elif source == CommandSource.STARTUP and self.top_drive_speed is not None:
            measured = self.limiter.measured_speed  # a spoofed sample moves nothing
            target = self.top_drive_speed if measured is None else measured
        command = self.limiter.limit(target, dt)
        published = self.policy.publishes(source, self.limiter.confirmed)
        self.limiter.commit(command, published)
        self.source_counts[CommandSource.NAMES[source]] += 1
        self._track_state(source, decision.fell_back, events)
        z_t = self._instant_of(value, now_ns)
        return TickResult(now_ns, command, u, value.z, value.zdot, source, events, published, z_t)

    def apply(self, action: OperatorAction) -> list[str]:
        """An operator action, taken or refused; the events that say which."""
        why = refusal(action, self.operator, self.settings.mode)
        if why is not None:
            return [Event(f"operator: refused {action.describe()}: {why}", EventKind.REFUSED)]
        if action.setpoint is not None:
            self.setpoint_target = action.setpoint
            return [Event(f"operator: setpoint {action.setpoint:g} rad/s", EventKind.OPERATOR)]
        if action.law is not None:
            if action.law == self.settings.mode:
                return [Event(f"operator: law {action.law} already in use", EventKind.OPERATOR)]
            setpoint = self.setpoint
            self.settings = dataclasses.replace(self.settings, mode=action.law)
            self.law = self.settings.build(self.safety, self.well)
            self.law.weight_on_bit_n = self.weight_on_bit
            self.law.retarget(setpoint)
            self.law.hold(self.limiter.command)
            self.policy.engaged = False  # the new law engages bumplessly from the drive's speed
            return [Event(f"operator: law {action.law}", EventKind.OPERATOR)]
        if action.engage and self.disengaged:
            self.disengaged = False
            return [Event("operator: engage", EventKind.OPERATOR)]
        if action.engage is False and not self.disengaged:
            self.disengaged = True
            self.disengaged_target = self._fallback_speed()
            return [
                Event(
                    f"operator: hand back, the drive to {self.disengaged_target:g} rad/s",
                    EventKind.OPERATOR,
                )
            ]
        return [Event(f"operator: {action.describe()}: already so", EventKind.OPERATOR)]

    def since_last_tick_s(self, now_ns: int) -> float:
        """The time since the last period [s] (a period before the first)."""
        last = self.last_tick_ns
        return self.period_s if last is None else max((now_ns - last) * 1e-9, 0.0)

    @property
    def ramp_done(self) -> bool:
        """The request the law works to has reached the operator's (or the floor's)."""
        return self.setpoint == max(self.setpoint_target, self.request_floor)

    def read_weight_on_bit(self, wob_n: float, at_ns: int) -> None:
        """The WOB the rig reads at ``at_ns`` (the drawworks' hook load): the friction map
        and the law's friction are read per unit of it."""
        self.weight_on_bit = wob_n
        self.law.weight_on_bit_n = wob_n
        if not self._wob_history or self._wob_history[-1][1] != wob_n:
            self._wob_history.append((at_ns, wob_n))

    def _instant_of(self, value: DelayedValue, now_ns: int) -> int:
        """The instant the bit speed ``value`` describes: tau before the command lands."""
        return value.t_ns if value.t_ns is not None else now_ns - self.tau_ns + self.lead_ns

    def _weight_on_bit_at(self, t_ns: int) -> float:
        """The WOB read at ``t_ns`` (the instant of the bit speed: tau ago), the bit's
        friction then being per unit of it."""
        for at_ns, wob in reversed(self._wob_history):
            if at_ns <= t_ns:
                return wob
        return self._wob_history[0][1] if self._wob_history else self.weight_on_bit

    def friction(self) -> FrictionEstimate:
        """The bit's friction as the controller has measured it, at the WOB read now."""
        return self.friction_map.estimate(self.weight_on_bit)

    def _ramp_setpoint(self, dt: float) -> None:
        """The request moves toward the operator's at ``operator.setpoint_rate_rad_s2``,
        never below ``request_floor``, and coming down slower near the stick-slip floor
        (:func:`~controller.floor.approach_share`)."""
        goal = max(self.setpoint_target, self.request_floor)
        gap = goal - self.setpoint
        if gap == 0.0:
            return
        step = self.operator.setpoint_rate_rad_s2 * dt
        if gap < 0.0:
            floor = stick_slip_floor(self.friction(), self.impedance)
            step *= approach_share(self.setpoint, floor)
        self.law.retarget(goal if abs(gap) <= step else self.setpoint + math.copysign(step, gap))

    def _track_state(self, source: int, fell_back: str, events: list[str]) -> None:
        """The driller's state of this period; a change is an event with its reason."""
        if self.disengaged or self.standby:
            state, why = (
                "standby",
                "handed back" if self.disengaged else "another writer holds the drive",
            )
        elif self.policy.latched:
            state, why = "fault", self.policy.latched
        elif source == CommandSource.FALLBACK:
            state, why = "fallback", fell_back or "feedback lost"
        elif source == CommandSource.STARTUP:
            state, why = "engaging", "waiting for a usable bit speed"
        else:
            state, why = "active", "feedback"
        if state != self.state:
            events.append(Event(f"state: {self.state} -> {state} ({why})", EventKind.STATE))
            self.state, self.state_reason = state, why

    def _report_slow_start(self, value: DelayedValue, dt: float, events: list[str]) -> None:
        """One event when feedback has not engaged ``STARTUP_REPORT_S`` after the start."""
        self.startup_s += dt
        if self.startup_reported or self.policy.fell_back or self.startup_s < STARTUP_REPORT_S:
            return
        self.startup_reported = True
        tau_ms = self.tau_ns * 1e-6
        if value.reason == SURFACE_SILENT:
            why = "no surface sample (the top drive's speed and torque are silent)"
        elif self.observer is None and self.gate.accepted == 0:
            why = "no bit-speed sample accepted (link silent, or every sample refused)"
        elif value.reason == LATE:
            why = f"samples arrive, none as recent as t - tau (latency above {tau_ms:.0f} ms?)"
        else:
            why = f"no usable z(t - tau) ({value.reason or value.kind})"
        self.startup_report = (
            f"feedback not engaged after {STARTUP_REPORT_S:g} s: {why}; the drive holds its speed"
        )
        events.append(Event(self.startup_report, EventKind.FALLBACK))

    @property
    def needs_surface(self) -> bool:
        """The law reads the surface signals, or the sensing observes the bit from them
        (surface sensing in place of a distrusted MWD included)."""
        return self.law.reads_surface or self.observer is not None or bool(self.distrusted)

    def surface_silent(self, now_ns: int) -> bool:
        """No surface sample within ``safety.stale_timeout_s``."""
        heard = self.last_surface_ns
        return heard is None or now_ns - heard > self.safety.stale_timeout_s * 1e9

    def _law_inputs(self, now_ns: int) -> tuple[DelayedValue, bool]:
        """z, z' at t - tau (NaN for a law on surface signals alone) and whether the data
        the law reads is stale; a law that reads the surface signals, or a sensing mode
        that observes the bit from them, also needs one within ``stale_timeout_s``."""
        silent = self.surface_silent(now_ns)
        query = now_ns - self.tau_ns + self.lead_ns
        if not self.law.reads_bit_speed:
            value, stale = DelayedValue(math.nan, math.nan, INTERPOLATED, 1), False
        elif self.observer is not None:
            value, stale = self.observer.evaluate(query), silent
            if value.kind != UNAVAILABLE:
                value = self._plausible(replace(value, z=value.z + self.bias))
        else:
            value, stale = self.delay_line.evaluate(query), self.gate.stale(now_ns)
            distrust = self._mwd_distrust(now_ns)
            self.distrusted = distrust
            if distrust:
                value, stale = self._surface_sensing(query, distrust), silent
        if self.needs_surface and silent:
            return DelayedValue(math.nan, math.nan, UNAVAILABLE, 0, SURFACE_SILENT), stale
        return value, stale

    def _mwd_distrust(self, now_ns: int) -> str:
        """Why the MWD is not believed now (a key of ``MWD_DISTRUSTED``), or ``""``; the
        plausibility check judges its samples every period, whichever rule speaks."""
        contradicted = self.plausibility is not None and self.plausibility.suspect()
        if self.stuck_mwd.stuck:
            return MWD_STUCK
        if self.jump_flood.flooded(now_ns):
            return MWD_JUMPS
        return MWD_IMPLAUSIBLE if contradicted else ""

    def _surface_sensing(self, query: int, distrust: str) -> DelayedValue:
        """The documented fallback of a distrusted MWD: the bit speed the plausibility
        check's surface observer sees (surface sensing), where it has a plausible one;
        else none, for the distrust's reason (feedback ends)."""
        if self.plausibility is not None:
            value = self._plausible(self.plausibility.observer.evaluate(query))
            if value.kind != UNAVAILABLE:
                return value
        return DelayedValue(math.nan, math.nan, UNAVAILABLE, 0, distrust)

    def _plausible(self, value: DelayedValue) -> DelayedValue:
        s = self.safety
        if math.isfinite(value.z) and s.bit_speed_min <= value.z <= s.bit_speed_max:
            return value
        return DelayedValue(math.nan, math.nan, UNAVAILABLE, 0, IMPLAUSIBLE)

    def _say_sensing(self, feedback: bool, events: list[str]) -> None:
        """An event when the law's bit speed moves from the MWD to surface sensing (the
        MWD distrusted) and back; counts the periods it is fed back from the surface."""
        on_surface = bool(self.distrusted) and feedback
        self.surface_sensing_ticks += on_surface
        said = self.distrusted if on_surface else ""
        if said == self.said_distrust:
            return
        if said:
            text = f"bit speed from surface sensing: {MWD_DISTRUSTED[said]}"
            events.append(Event(text, EventKind.FALLBACK))
        elif not self.distrusted:
            events.append(
                Event("bit speed from the MWD again: it agrees with the surface", EventKind.STATE)
            )
        self.said_distrust = said

    def _track_stick(self, z: float, events: list[str]) -> None:
        stuck = z <= self.settings.stick_threshold
        if stuck and not self.stuck:
            events.append(Event("stick detected", EventKind.STICK))
        elif self.stuck and not stuck:
            events.append(Event("bit slipping again", EventKind.STICK))
        self.stuck = stuck

    def counters(self) -> dict[str, object]:
        return {
            "accepted": self.gate.accepted,
            "rejected": dict(self.gate.rejected),
            "rejected_total": sum(self.gate.rejected.values()),
            "non_finite_targets": self.limiter.non_finite_targets,
            "sources": dict(self.source_counts),
            "latency_ms": self.latency.summary(),
            "sensing": self.settings.sensing,
            "observer_bias": self.bias if self.settings.sensing == "fused" else None,
            "fusion": {"samples": self.bias_samples, "outliers": self.fusion_outliers},
            "mwd_stuck": self.stuck_mwd.stuck,
            "mwd_distrusted": self.distrusted or None,
            "surface_sensing_s": self.surface_sensing_ticks * self.period_s,
            "implausible_surface": self.implausible_surface,
            "mwd_plausibility": None if self.plausibility is None else self.plausibility.counts(),
            "startup_report": self.startup_report,
        }
