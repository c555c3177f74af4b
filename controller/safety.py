"""Safety in one place: the measurement gate, the command limiter and the fallback policy.

* :class:`MeasurementGate` checks every bit-speed sample before it reaches the delay line
  (tool fault, NaN or infinite, outside ``[bit_speed_min, bit_speed_max]``, taken in the
  future beyond ``future_tolerance_s``, older than the delay line's horizon) and owns the
  counts of what it refused, by reason.
* :class:`CommandLimiter` turns any target into the command that is published: a
  non-finite target is refused (the previous command stands, counted), then saturation to
  ``[min_speed, max_speed]`` and the acceleration limit, relative to the last command
  published, or before the first one to the top drive's measured speed.  It is applied to
  every command, whatever its source (feedback, hold, fallback, start-up).  The maths is
  :func:`limit_command`, pure, which the offline study loop compiles too.
* :class:`FallbackPolicy` decides who commands each period: the law (the delay line covers
  t - tau, interpolated or extrapolated within the horizon, and a law that reads the
  surface signals has one within ``stale_timeout_s``), a hold (a short gap around
  t - tau while samples still arrive), the operator's fallback speed (nothing accepted for
  ``stale_timeout_s``, latency above tau beyond the extrapolation horizon; or, latched
  until restart, a law that produced a non-finite target), or start-up (feedback not yet
  engaged: hold the top drive where it is).  A (re)started controller in realtime
  publishes nothing until it has heard the top drive's speed, so that a restart does not
  kick the drive.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections import deque
from dataclasses import dataclass, field

from controller.delay_line import EXTRAPOLATED, GAP, INTERPOLATED, DelayedValue
from rigkit.events import Event, EventKind
from rigkit.settings import MAX_ACCELERATION, MAX_SPEED_RAD_S, Settings, require, setting
from rigkit.wire import MWD_STATUS_OK, CommandSource

SURFACE_SILENT = "surface_silent"  # a law that reads the surface signals has none fresh
IMPLAUSIBLE = "implausible"  # the surface observer gives a bit speed outside the range
MWD_STUCK = "mwd_stuck"  # the MWD repeats one value while the surface moves
MWD_IMPLAUSIBLE = "mwd_implausible"  # the MWD contradicts what the surface says of the bit
MWD_JUMPS = "mwd_jumps"  # implausible jumps one after another: forged or faulty samples
MWD_DISTRUSTED = {  # why the MWD is not believed, as the driller reads it
    MWD_STUCK: "the MWD repeats one value while the surface moves (tool stuck)",
    MWD_IMPLAUSIBLE: "the MWD contradicts the surface signals (forged or faulty samples)",
    MWD_JUMPS: "the MWD jumps faster than a bit can turn (forged or faulty samples)",
}
JUMP_FLOOD_WINDOW_S = 1.0
JUMP_FLOOD_COUNT = 20  # within the window: 10 % of a 200 Hz tool, twice a 5 % corruption
REJECT_REASONS = (
    "non_finite",
    "out_of_range",
    "too_old",
    "future",
    "duplicate",
    "tool_fault",
    "clock_unknown",  # dropped while waiting for the tool's clock (the queue was full)
    "repeated_sequence",  # a sequence number the source sent moments ago (forged, replayed)
    "over_rate",  # more samples than any tool sends: a flood
    "implausible_jump",  # a change of bit speed no bit can make in the time between
)
JUMP_MARGIN_RAD_S = 0.5  # noise and quantisation allowed on top of the acceleration bound
MIN_DRIVE_RATING_RAD_S = 1.0  # no top drive is rated below 10 rpm


@dataclass(frozen=True)
class SafetySettings(Settings):
    """The ``[safety]`` table: the command's range and acceleration, the measurement gate's
    bounds and the fallback."""

    SECTION = "safety"

    min_speed: float = setting(
        0.0, unit="rad/s", ge=0.0, le=MAX_SPEED_RAD_S, help="lowest command (<= the rating)"
    )
    max_speed: float = setting(
        120.0, unit="rad/s", gt=0.0, le=MAX_SPEED_RAD_S, help="highest command (<= the rating)"
    )
    max_acceleration: float = setting(
        60.0, unit="rad/s^2", gt=0.0, le=MAX_ACCELERATION, help="the command's rate limit"
    )
    fallback_speed: float = setting(
        -1.0,
        unit="rad/s",
        ge=-1.0,
        le=MAX_SPEED_RAD_S,
        help="< 0: Omega0 (paper) or the integrator's speed (product)",
    )
    stale_timeout_s: float = setting(
        0.5, unit="s", gt=0.0, le=3600.0, help="no accepted sample this long: fallback"
    )
    max_extrapolation_s: float = setting(
        0.05, unit="s", ge=0.0, le=10.0, help="how far the delay line extrapolates a late sample"
    )
    bit_speed_min: float = setting(
        -10.0, unit="rad/s", ge=-MAX_SPEED_RAD_S, le=MAX_SPEED_RAD_S, help="lowest plausible z"
    )
    bit_speed_max: float = setting(
        250.0, unit="rad/s", ge=-MAX_SPEED_RAD_S, le=MAX_SPEED_RAD_S, help="highest plausible z"
    )
    future_tolerance_s: float = setting(
        0.05, unit="s", ge=0.0, le=60.0, help="a sample taken later than now + this is refused"
    )
    drive_rating_rad_s: float = setting(
        150.0,
        unit="rad/s",
        ge=MIN_DRIVE_RATING_RAD_S,
        le=MAX_SPEED_RAD_S,
        help="the top drive's rated speed: max_speed may not exceed it",
    )
    mwd_plausibility_rad_s: float = setting(
        3.0,
        unit="rad/s",
        ge=0.0,
        le=100.0,
        help="MWD samples this far from the surface's steady bit are suspect; 0: no check",
    )
    mwd_bias_rad_s: float = setting(
        1.0,
        unit="rad/s",
        ge=0.0,
        le=100.0,
        help="MWD samples this far from the surface's steady bit on average over 2 s are "
        "suspect (a shadow stream, a drifted tool); 0: no check",
    )
    mwd_max_rate_hz: float = setting(
        1000.0, unit="Hz", ge=0.01, le=100_000.0, help="samples beyond this rate (1 s) refused"
    )
    # the paper's bit: friction and string torque over I_B, about 340 rad/s^2
    mwd_max_bit_acceleration_rad_s2: float = setting(
        1000.0,
        unit="rad/s^2",
        ge=0.0,
        le=1e6,
        help="a sample needing a faster bit acceleration is refused; 0: no check",
    )

    @classmethod
    def unchecked(cls, **values: float) -> SafetySettings:
        """Settings outside the ranges a config may give: the ideal velocity source of the
        offline studies (no limit any command reaches).  Never built from a config."""
        settings = object.__new__(cls)
        for f in dataclasses.fields(cls):
            object.__setattr__(settings, f.name, values.get(f.name, f.default))
        return settings

    def validate(self) -> None:
        rating = self.drive_rating_rad_s
        for key in ("min_speed", "max_speed", "fallback_speed"):
            require(
                getattr(self, key) <= rating,
                f"safety.{key}: must not exceed drive_rating_rad_s = {rating:g} rad/s, "
                f"got {getattr(self, key)!r}",
            )
        require(self.min_speed < self.max_speed, "safety.min_speed: must be below max_speed")
        require(
            self.bit_speed_min < self.bit_speed_max,
            "safety.bit_speed_min: must be below bit_speed_max",
        )


class JumpFlood:
    """Implausible jumps one after another.  A faulty frame now and then is refused and
    forgotten; ``JUMP_FLOOD_COUNT`` within ``JUMP_FLOOD_WINDOW_S`` are forged or faulty
    samples, and the MWD is not to be trusted until they stop (a forged value that slips
    through a gap between real samples would otherwise steer the law)."""

    def __init__(self) -> None:
        self._times: deque[int] = deque(maxlen=JUMP_FLOOD_COUNT)

    def add(self, t_ns: int) -> None:
        self._times.append(t_ns)

    def flooded(self, now_ns: int) -> bool:
        full = len(self._times) == JUMP_FLOOD_COUNT
        return full and now_ns - self._times[0] <= JUMP_FLOOD_WINDOW_S * 1e9


class MeasurementGate:
    """Checks each sample; counts accepted ones and rejections by reason."""

    def __init__(self, safety: SafetySettings, horizon_ns: int):
        self.safety = safety
        self.horizon_ns = horizon_ns
        self.future_ns = int(safety.future_tolerance_s * 1e9)
        self.accepted = 0
        self.last_accept_ns: int | None = None
        self.last_sample: tuple[int, float] | None = None  # (t_sample_ns, z) last accepted
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)

    def value_refusal(self, value: float, status: int) -> str | None:
        """The reason to refuse a sample for its value alone, whenever it was taken."""
        if status != MWD_STATUS_OK:
            return "tool_fault"
        if not math.isfinite(value):
            return "non_finite"
        if not self.safety.bit_speed_min <= value <= self.safety.bit_speed_max:
            return "out_of_range"
        return None

    def usable_value(self, value: float, status: int) -> bool:
        return self.value_refusal(value, status) is None

    def refusal(self, t_sample_ns: int, value: float, arrival_ns: int, status: int) -> str | None:
        """The reason to refuse a sample, or None if it may enter the delay line."""
        reason = self.value_refusal(value, status)
        if reason is not None:
            return reason
        if t_sample_ns > arrival_ns + self.future_ns:
            return "future"
        if arrival_ns - t_sample_ns > self.horizon_ns:
            return "too_old"
        if self.implausible_jump(t_sample_ns, value):
            return "implausible_jump"
        return None

    def implausible_jump(self, t_sample_ns: int, value: float) -> bool:
        """The change from the last accepted sample needs a bit acceleration above
        ``safety.mwd_max_bit_acceleration_rad_s2`` (a corrupted or forged value)."""
        limit = self.safety.mwd_max_bit_acceleration_rad_s2
        if limit <= 0.0 or self.last_sample is None:
            return False
        t_last, z_last = self.last_sample
        allowed = limit * abs(t_sample_ns - t_last) * 1e-9 + JUMP_MARGIN_RAD_S
        return abs(value - z_last) > allowed

    def reject(self, reason: str) -> None:
        self.rejected[reason] += 1

    def accept(self, arrival_ns: int, t_sample_ns: int, value: float) -> None:
        self.accepted += 1
        self.last_accept_ns = arrival_ns
        self.last_sample = (t_sample_ns, value)

    def reframe(self) -> None:
        """The samples' instants moved (the tool clock's estimate changed): the last
        accepted one's instant is in the old frame, and no jump is judged against it."""
        self.last_sample = None

    def stale(self, now_ns: int) -> bool:
        return self.last_accept_ns is None or (
            now_ns - self.last_accept_ns > self.safety.stale_timeout_s * 1e9
        )


class SequenceCheck:
    """One source's sequence numbers, modulo the width its link carries (256 on CAN,
    2^32 on Zenoh).  A number seen within ``repeat_window_s`` is refused: the same seq
    again, with whatever timestamp, is a replay or a forgery (the window must be shorter
    than the wrap time, 256 samples: 1.28 s at 200 Hz).  Forward jumps count the lost
    samples; numbers behind the newest count as reordered (they are still valid data)."""

    def __init__(self, modulo: int, repeat_window_s: float = 0.25):
        self.modulo = modulo
        self.window_ns = int(repeat_window_s * 1e9)
        self.newest: int | None = None
        self.gaps = 0
        self.reordered = 0
        self._recent: dict[int, int] = {}  # seq -> arrival
        self._order: deque[tuple[int, int]] = deque()

    def refusal(self, seq: int, arrival_ns: int) -> str | None:
        """``repeated_sequence`` for a number seen within the window, else None (and the
        number is remembered)."""
        while self._order and self._order[0][0] < arrival_ns - self.window_ns:
            at, old = self._order.popleft()
            if self._recent.get(old) == at:
                del self._recent[old]
        seq %= self.modulo
        if seq in self._recent:
            return "repeated_sequence"
        self._recent[seq] = arrival_ns
        self._order.append((arrival_ns, seq))
        if self.newest is not None:
            ahead = (seq - self.newest) % self.modulo
            if ahead > self.modulo // 2:
                self.reordered += 1
                return None
            self.gaps += ahead - 1
        self.newest = seq
        return None


class RateLimit:
    """A token bucket: ``rate_hz`` items a second on average, bursts of one second's
    worth (a tool that delivers a buffered batch after a dropout stays within it).  The
    credit is kept in integer nanoseconds, so that no rounding drifts it."""

    def __init__(self, rate_hz: float):
        self.cost_ns = max(round(1e9 / rate_hz), 1)
        self.capacity_ns = max(self.cost_ns * max(round(rate_hz), 1), self.cost_ns)
        self.credit_ns = self.capacity_ns
        self.last_ns: int | None = None

    def allow(self, now_ns: int) -> bool:
        if self.last_ns is not None:
            self.credit_ns = min(self.capacity_ns, self.credit_ns + max(now_ns - self.last_ns, 0))
        self.last_ns = now_ns
        if self.credit_ns >= self.cost_ns:
            self.credit_ns -= self.cost_ns
            return True
        return False


class StuckSignal:
    """An MWD stream stuck at one value: the same reading (not a stuck bit's 0) for
    ``after_s`` and ``min_samples`` samples while the string-top speed moved by more than
    ``MOVED``."""

    MOVED = 0.5  # rad/s

    def __init__(self, after_s: float, min_samples: int):
        self.after_ns = int(after_s * 1e9)
        self.min_samples = min_samples
        self.value = math.nan
        self.since_ns = 0
        self.count = 0
        self.low = self.high = math.nan
        self.stuck = False

    def observe(self, t_ns: int, value: float, surface_speed: float, floor: float) -> None:
        """One accepted sample; a stuck bit (|value| <= ``floor``) reads 0 for good reason."""
        if value != self.value or abs(value) <= floor:
            self.value, self.since_ns, self.count = value, t_ns, 0
            self.low = self.high = surface_speed
            self.stuck = False
            return
        self.count += 1
        if math.isfinite(surface_speed):
            self.low = min(self.low, surface_speed) if math.isfinite(self.low) else surface_speed
            self.high = max(self.high, surface_speed) if math.isfinite(self.high) else surface_speed
        moved = self.high - self.low > self.MOVED if math.isfinite(self.high) else False
        long = t_ns - self.since_ns >= self.after_ns and self.count >= self.min_samples
        self.stuck = long and moved


def limit_command(
    target: float, previous: float, dt: float, lo: float, hi: float, max_acceleration: float
) -> float:
    """Saturate ``target`` to [lo, hi], then move at most ``max_acceleration * dt`` from
    ``previous`` (itself in [lo, hi]).  Pure; compiled by the offline study loop too."""
    saturated = min(max(target, lo), hi)
    step = max_acceleration * dt
    return min(max(saturated, previous - step), previous + step)


class CommandLimiter:
    """The last gate before a command is published; see :func:`limit_command`."""

    CONFIRMATIONS = 5  # measured speeds that must agree before the first command
    AGREE = 1.0  # rad/s

    def __init__(self, safety: SafetySettings, initial: float):
        self.safety = safety
        self.command = self.saturate(initial)
        self.published = False
        self.non_finite_targets = 0
        self._measured: deque[float] = deque(maxlen=self.CONFIRMATIONS)

    def saturate(self, value: float) -> float:
        return min(max(value, self.safety.min_speed), self.safety.max_speed)

    def measured(self, top_drive_speed: float) -> None:
        """The top drive's speed as measured: the median of the last ``CONFIRMATIONS``
        (:attr:`measured_speed`) is the reference until a command is published."""
        if not math.isfinite(top_drive_speed):
            return
        self._measured.append(top_drive_speed)
        if not self.published:
            self.command = self.saturate(statistics.median(self._measured))

    @property
    def measured_speed(self) -> float | None:
        """The median of the last measured speeds: a lone spoofed sample moves nothing."""
        return statistics.median(self._measured) if self._measured else None

    @property
    def confirmed(self) -> bool:
        """The top drive's speed is known: ``CONFIRMATIONS`` measurements in a row agree
        within ``AGREE`` (or a command was published already)."""
        m = self._measured
        return self.published or (len(m) == self.CONFIRMATIONS and max(m) - min(m) <= self.AGREE)

    def limit(self, target: float, dt: float) -> float:
        s = self.safety
        if not math.isfinite(target):
            self.non_finite_targets += 1
            target = self.command
        return limit_command(target, self.command, dt, s.min_speed, s.max_speed, s.max_acceleration)

    def commit(self, command: float, published: bool) -> None:
        if published or not self.published:
            self.command = command
        self.published = self.published or published


@dataclass
class Decision:
    source: int
    engage: bool = False
    fell_back: str = ""  # the reason, when feedback was lost this period
    events: list[str] = field(default_factory=list)

    @property
    def feedback(self) -> bool:
        return self.source in (CommandSource.FEEDBACK, CommandSource.EXTRAPOLATED)


class FallbackPolicy:
    """Who commands this period; see the module docstring."""

    def __init__(self, safety: SafetySettings, silent_until_heard: bool):
        self.safety = safety
        self.silent_until_heard = silent_until_heard
        self.engaged = False
        self.fell_back = False
        self.latched = ""  # a fault that keeps the fallback until restart

    def decide(self, value: DelayedValue, stale: bool) -> Decision:
        if self.latched:
            return Decision(CommandSource.FALLBACK)
        usable = value.kind == INTERPOLATED or (value.kind == EXTRAPOLATED and not stale)
        if usable:
            engage = not self.engaged
            source = (
                CommandSource.FEEDBACK if value.kind == INTERPOLATED else CommandSource.EXTRAPOLATED
            )
            decision = Decision(source, engage=engage)
            if engage:
                text = "feedback recovered" if self.fell_back else "feedback engaged"
                decision.events.append(Event(text, EventKind.STATE))
            self.engaged = True
            return decision
        if self.engaged and not stale and value.reason == GAP:
            return Decision(CommandSource.HOLD)
        if self.engaged:
            timeout = self.safety.stale_timeout_s
            if value.reason == SURFACE_SILENT:
                reason = f"no surface sample for {timeout:g} s"
            elif value.reason == IMPLAUSIBLE:
                reason = "the surface observer's bit speed is implausible"
            elif value.reason in MWD_DISTRUSTED:
                reason = MWD_DISTRUSTED[value.reason]
            elif stale:
                reason = f"stale data, nothing accepted for {timeout:g} s"
            else:
                reason = "no sample after t - tau (link silent, or latency above tau)"
            return self.lose_feedback(reason)
        return Decision(CommandSource.FALLBACK if self.fell_back else CommandSource.STARTUP)

    def lose_feedback(self, reason: str, latch: bool = False) -> Decision:
        """Feedback ends now; a latched loss keeps the fallback until the service restarts."""
        if latch:
            self.latched = reason
        self.engaged = False
        self.fell_back = True
        return Decision(CommandSource.FALLBACK, fell_back=reason)

    def publishes(self, source: int, top_drive_heard: bool) -> bool:
        return not (
            self.silent_until_heard and source == CommandSource.STARTUP and not top_drive_heard
        )
