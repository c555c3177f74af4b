"""The MWD tool's own clock, estimated on the controller's: offset and drift.

The tool stamps each sample with its own clock.  Arrival times alone cannot tell the
clock offset from the link's latency, so the controller runs a two-way exchange over the
MWD link: every ``probe_interval_s`` (ten times faster for the first probes and while the
estimate is not reliable) it sends a
:class:`~rigkit.wire.ClockProbe` at t1 (its clock); the tool answers with its clock
t2 at the instant the probe arrived; the reply arrives at t4.  Then

    offset = t2 - (t1 + t4) / 2,   exact when the downlink and uplink latencies are equal;

a latency asymmetry a = d_down - d_up biases it by a / 2 (the residual of the method).
Replies whose round trip is within ``rtt_slack_s`` (the runtime adds its loop period to
the 3 ms default) of the shortest of the last 20 are kept (the longer ones were queued);
the offset and its drift are the least-squares line through the last ``window`` of them (two
minutes at 1 Hz: jitter of a few ms then costs a few ppm; no drift is fitted over less
than 30 s).  Selecting the least delayed replies biases the offset by up to half the
uplink's jitter when the downlink has none.  A
reply far from that line (``step_s``), confirmed by the next one, is a step of the tool's
clock: an event, and the line restarts from the new points.  The estimate is ``reliable``
with three points whose standard error (scatter / sqrt(n)) is below ``tolerance_s``; until
then samples wait (:class:`ToolClock` keeps them for the controller), and the controller
does not engage on them.

The tool answers each probe once.  A second reply to the probe answered last, with
another tool time (more than ``tolerance_s`` apart), is a forged reply on the link (on a
CAN bus anyone can answer the probe they see): both are dropped and the estimate is put
back as it was before the first came (its exchanges, its shortest round trip);
counted (``replies_conflicting``) and reported at the 1st, 10th, 100th...  A forger that
answers first therefore moves nothing while the tool answers too, and once it stops the
estimate goes on from the tool's own replies.  A reply to an older probe is unmatched
(an answer to a stale probe removes nothing).  A reply is also held against the MWD's own
stream: every sample was taken before it arrived, so the offset is at least t_tool -
arrival of the samples of the last 2 s (at the 90th percentile of them: a tenth forged
moves nothing); a reply that would put them more than ``causal_margin_s`` in the future
is forged (or the tool's clock stepped back: followed 2 s late), not used, counted
(``replies_acausal``) and said at the 1st, 10th, 100th, and its probe still awaits the
tool's answer.  A forger that answers alone with a tool time behind the tool's therefore
moves nothing either; one ahead of it is caught only by the tool's own answer.

A link that never answers (a replayed log, a one-way telemetry channel, or a loaded
start-up whose first replies come late): after
``one_way_after_s`` without a reply, the offset is the largest t_tool - arrival seen over
the last minute plus the link's assumed minimum latency ``link_latency_s`` (method
``one_way``); its residual is the error of that assumption, and the amount by which the
least delayed sample of the minute was itself later than the link's floor.  The second
is seen in the data: the estimate is ``reliable`` only while the two least delayed samples
of the minute lie within ``one_way_tolerance_s`` of each other (a fast link's do, by
microseconds; a mud-pulse link's, a value every few seconds 3-20 s late, lie seconds
apart, and its one-way offset is shown as the unreliable estimate it is).  Until then the
samples wait, except for fused sensing, which places them on the estimate and tolerates
its error over ``law.fusion_window_s``.  The first reply ends the one-way estimate: the
exchanges start their own, and are not held against the one-way offset (a backlog of
samples at start-up can make it look reliable and be far off: no step of the tool's
clock).  ``method = "none"`` trusts the
tool's timestamps as the controller's clock.
"""

from __future__ import annotations

import copy
import heapq
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from rigkit.events import DecadeReport, Event, EventKind
from rigkit.settings import Settings, setting
from rigkit.wire import ClockProbe

METHODS = ("two_way", "one_way", "none")
PROBE_ID_MODULO = 256  # the DBC's ProbeId
FAST_PROBES = 10
RTT_MEMORY = 20  # the shortest round trip is taken over the last 20 replies
DRIFT_SPAN_S = 30.0
OUTLIER_SIGMAS = 4.0  # an exchange this many robust sigmas off the line is dropped
MAD_TO_SIGMA = 1.4826  # a drift is fitted over at least this much of the probes' history
ONE_WAY_WINDOW_NS = 60_000_000_000  # the least delayed sample of the last minute
MAX_ONE_WAY_NS = 1_800_000_000_000  # half an hour: the CAN stamps' unwrap range
CAUSAL_WINDOW_NS = 2_000_000_000  # the samples a reply is held against
CAUSAL_QUANTILE = 0.9  # of their t_tool - arrival: a tenth of them forged moves nothing


@dataclass(frozen=True)
class ClockSyncSettings(Settings):
    """The controller's ``[clock]`` table."""

    SECTION = "clock"

    method: str = setting(
        "two_way",
        choices=METHODS,
        help="two_way (probes and replies), one_way (a link that cannot answer), none",
    )
    probe_interval_s: float = setting(
        1.0, unit="s", ge=0.01, le=60.0, help="a probe this often once the clock is known"
    )
    window: int = setting(120, ge=3, le=1000, help="exchanges the offset and drift are fitted on")
    rtt_slack_s: float = setting(
        0.003, unit="s", ge=0.0, le=10.0, help="a reply this much slower than the quickest: queued"
    )
    tolerance_s: float = setting(
        0.002, unit="s", gt=0.0, le=1.0, help="the fit's scatter below which it is reliable"
    )
    step_s: float = setting(
        0.05, unit="s", gt=0.0, le=3600.0, help="a larger jump, confirmed, is a step"
    )
    one_way_after_s: float = setting(
        3.0, unit="s", gt=0.0, le=3600.0, help="no reply this long: the one-way estimate"
    )
    link_latency_s: float = setting(
        0.02, unit="s", ge=0.0, le=60.0, help="one_way: the link's assumed minimum latency"
    )
    one_way_tolerance_s: float = setting(
        0.1,
        unit="s",
        gt=0.0,
        le=60.0,
        help="one_way: reliable once the two least delayed samples of a minute are this close",
    )
    causal_margin_s: float = setting(
        0.02,
        unit="s",
        ge=0.0,
        le=10.0,
        help="a reply that puts the MWD's recent samples this far in the future: refused",
    )
    max_pending: int = setting(
        20_000, ge=1, le=10_000_000, help="samples held while the clock is not yet known"
    )


def _line(pts: list[Exchange]) -> tuple[float, float, int, list[float]]:
    """Least squares offset = at_ref + slope (t - ref) [ns, ns/s], ref the newest midpoint;
    flat unless the points span ``DRIFT_SPAN_S``.  With the residuals."""
    ref = pts[-1].mid_ns
    xs = [(p.mid_ns - ref) * 1e-9 for p in pts]
    ys = [float(p.offset_ns) for p in pts]
    n = len(pts)
    mean_x, mean_y = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mean_x) ** 2 for x in xs)
    slope = 0.0
    if n >= 5 and xs[-1] - xs[0] >= DRIFT_SPAN_S and sxx > 0.0:
        slope = sum((x - mean_x) * (y - mean_y) for x, y in zip(xs, ys, strict=True)) / sxx
    at_ref = mean_y - slope * mean_x
    return at_ref, slope, ref, [y - (at_ref + slope * x) for x, y in zip(xs, ys, strict=True)]


@dataclass(frozen=True)
class Exchange:
    mid_ns: int  # (t1 + t4) / 2 on the controller's clock
    offset_ns: int  # t2 - mid
    rtt_ns: int


class ToolClock:
    """Offset (tool minus controller) and drift of the tool's clock; see the module doc."""

    def __init__(self, settings: ClockSyncSettings, start_ns: int = 0):
        self.settings = settings
        self.start_ns = start_ns
        self._sent: dict[int, int] = {}
        self._next_probe_ns = start_ns
        self.probes_sent = 0
        self.replies = 0
        self.replies_unmatched = 0
        self.replies_conflicting = 0
        self.replies_acausal = 0
        self._acausal_report = DecadeReport()
        self._recent_stamps: deque[tuple[int, int]] = deque()  # arrival, t_tool - arrival
        self._conflicts_report = DecadeReport()
        # the probe answered last, its tool time and the estimate before its reply came
        self._last_answer: tuple[int, int, tuple[Any, ...]] | None = None
        self.steps = 0
        self._points: deque[Exchange] = deque(maxlen=settings.window)
        self._suspect: Exchange | None = None
        self._min_rtt_ns: int | None = None
        self._rtts: deque[int] = deque(maxlen=RTT_MEMORY)
        self._line: tuple[float, float, int] | None = None  # offset at ref, slope, ref
        self._one_way: deque[tuple[int, int]] = deque()
        self.method = settings.method
        self.reliable = settings.method == "none"
        self.scatter_ns = 0.0
        self.one_way_spacing_ns: int | None = None

    # probes
    def due_probe(self, now_ns: int) -> ClockProbe | None:
        if self.settings.method != "two_way" or now_ns < self._next_probe_ns:
            return None
        interval = self.settings.probe_interval_s
        if self.probes_sent < FAST_PROBES or not self.reliable:
            interval /= 10.0
        self._next_probe_ns = now_ns + int(interval * 1e9)
        probe_id = self.probes_sent % PROBE_ID_MODULO
        self._sent[probe_id] = now_ns
        self.probes_sent += 1
        return ClockProbe(now_ns, probe_id)

    def on_reply(self, tool_ns: int, probe_id: int, arrival_ns: int) -> list[str]:
        probe_id %= PROBE_ID_MODULO
        sent = self._sent.pop(probe_id, None)
        if sent is None or arrival_ns < sent:
            last = self._last_answer
            if last is not None and last[0] == probe_id:
                return self._second_reply(tool_ns, last)
            self.replies_unmatched += 1
            return []
        x = Exchange(
            (sent + arrival_ns) // 2, tool_ns - (sent + arrival_ns) // 2, arrival_ns - sent
        )
        ahead = self._ahead_of_samples(x.offset_ns)
        if ahead is not None:
            self._sent[probe_id] = sent  # the tool's own answer may still come
            return self._acausal(probe_id, ahead)
        self.replies += 1
        if self.method == "one_way":
            # the one-way offset was an assumption of the link's latency, not a measurement:
            # the replies start their own estimate, and are not judged (a step) against it
            self.method = "two_way"
            self._line, self.reliable, self._suspect = None, False, None
            self._points.clear()
        self._last_answer = (probe_id, tool_ns, self._state())
        # the shortest round trip of the recent replies: a lucky early one must not shut out
        # all that follow
        self._rtts.append(x.rtt_ns)
        self._min_rtt_ns = min(self._rtts)
        quick = self._min_rtt_ns + self.settings.rtt_slack_s * 1e9
        if x.rtt_ns > quick:
            return []  # queued somewhere: its midpoint is not the tool's instant
        if any(p.rtt_ns > quick for p in self._points):
            # kept before a quicker reply showed that they were queued too: they go, and a
            # change of the estimate they caused is not a step of the tool's clock
            self._points = deque(
                (p for p in self._points if p.rtt_ns <= quick), maxlen=self.settings.window
            )
            self._line, self.reliable, self._suspect = None, False, None
            if self._points:
                self._fit()
        return self._accept(x)

    def _second_reply(self, tool_ns: int, last: tuple[int, int, tuple[Any, ...]]) -> list[str]:
        """Another reply to the probe answered last: the same tool time is a duplicate;
        another is a forgery, and both replies go (see the module's docstring)."""
        probe_id, first_tool_ns, before = last
        apart = tool_ns - first_tool_ns
        if abs(apart) <= self.settings.tolerance_s * 1e9:
            self.replies_unmatched += 1
            return []
        self._restore(before)
        self._last_answer = None
        self.replies_conflicting += 1
        count = self.replies_conflicting
        if not self._conflicts_report.due(count):
            return []
        return [
            Event(
                f"tool clock: two replies to probe {probe_id}, {apart * 1e-6:+.1f} ms apart: "
                f"a forged reply on the MWD link, both dropped ({count} so far)",
                EventKind.CLOCK,
            )
        ]

    def _ahead_of_samples(self, offset_ns: int) -> int | None:
        """How far ``offset_ns`` would put the MWD's samples of the last
        ``CAUSAL_WINDOW_NS`` in the future (each was taken before it arrived, so the offset
        is at least their t_tool - arrival: at its ``CAUSAL_QUANTILE``, so that a few forged
        stamps move nothing), when beyond ``causal_margin_s``; else None."""
        if not self._recent_stamps:
            return None
        stamps = sorted(d for _, d in self._recent_stamps)
        floor = stamps[int(CAUSAL_QUANTILE * len(stamps))]  # below len: the quantile is < 1
        ahead = floor - offset_ns
        return ahead if ahead > self.settings.causal_margin_s * 1e9 else None

    def _acausal(self, probe_id: int, ahead_ns: int) -> list[str]:
        self.replies_acausal += 1
        count = self.replies_acausal
        if not self._acausal_report.due(count):
            return []
        return [
            Event(
                f"tool clock: a reply to probe {probe_id} would put the MWD's samples "
                f"{ahead_ns * 1e-6:.1f} ms in the future: a forged reply (or the tool's clock "
                f"stepped back), not used ({count} so far)",
                EventKind.CLOCK,
            )
        ]

    # what a reply may change, to be put back should it prove forged
    REPLY_STATE = ("_points", "_line", "reliable", "_suspect", "scatter_ns", "_rtts", "_min_rtt_ns")

    def _state(self) -> tuple[object, ...]:
        return tuple(copy.copy(getattr(self, name)) for name in self.REPLY_STATE)

    def _restore(self, state: tuple[Any, ...]) -> None:
        for name, value in zip(self.REPLY_STATE, state, strict=True):
            setattr(self, name, value)

    def _accept(self, x: Exchange) -> list[str]:
        events: list[str] = []
        predicted = self.offset_at(x.mid_ns)
        if predicted is not None and self.reliable:
            jump = x.offset_ns - predicted
            if abs(jump) > self.settings.step_s * 1e9:
                if (
                    self._suspect is None
                    or abs(x.offset_ns - self._suspect.offset_ns) > abs(jump) / 2
                ):
                    self._suspect = x
                    return events
                self.steps += 1
                events.append(
                    Event(f"tool clock stepped by {jump * 1e-6:+.1f} ms", EventKind.CLOCK)
                )
                self._points.clear()
                self._points.append(self._suspect)
                self.reliable = False
        self._suspect = None
        self._points.append(x)
        was = self.reliable
        self._fit()
        if self.reliable and not was:
            offset = self.offset_at(x.mid_ns) or 0.0
            events.append(
                Event(
                    f"tool clock: offset {offset * 1e-6:+.1f} ms, drift {self.drift_ppm:+.1f} "
                    f"ppm ({len(self._points)} probes, scatter {self.scatter_ns * 1e-6:.2f} ms)",
                    EventKind.CLOCK,
                )
            )
        elif was and not self.reliable:
            events.append(
                Event(
                    f"tool clock estimate unreliable: scatter {self.scatter_ns * 1e-6:.1f} ms",
                    EventKind.CLOCK,
                )
            )
        return events

    def _fit(self) -> None:
        """The line through the kept exchanges; those far off it (a startup hiccup of the
        link) are dropped from the window, so that they cannot keep it unreliable."""
        for _ in range(2):
            at_ref, slope, ref, residuals = _line(list(self._points))
            spread = sorted(abs(r) for r in residuals)[len(residuals) // 2] * MAD_TO_SIGMA
            limit = max(OUTLIER_SIGMAS * spread, self.settings.tolerance_s * 1e9)
            keep = [p for p, r in zip(self._points, residuals, strict=True) if abs(r) <= limit]
            if len(keep) == len(self._points) or len(keep) < 3:
                break
            self._points = deque(keep, maxlen=self.settings.window)
        n = len(residuals)
        self.scatter_ns = math.sqrt(sum(r * r for r in residuals) / n)
        self._line = (at_ref, slope, ref)
        standard_error = self.scatter_ns / math.sqrt(n)
        self.reliable = n >= 3 and standard_error <= self.settings.tolerance_s * 1e9

    # one-way fallback
    def on_sample(self, tool_ns: int, arrival_ns: int) -> list[str]:
        """Every sample: the floor replies are held against, and the offset when the tool
        never answers."""
        s = self.settings
        if abs(tool_ns - arrival_ns) > MAX_ONE_WAY_NS:
            return []  # no tool clock is that far off: a forged or corrupted stamp
        self._recent_stamps.append((arrival_ns, tool_ns - arrival_ns))
        while self._recent_stamps[0][0] < arrival_ns - CAUSAL_WINDOW_NS:
            self._recent_stamps.popleft()
        if s.method == "none" or (s.method == "two_way" and self.replies > 0):
            return []
        self._one_way.append((arrival_ns, tool_ns - arrival_ns))
        while self._one_way and self._one_way[0][0] < arrival_ns - ONE_WAY_WINDOW_NS:
            self._one_way.popleft()
        waited = (arrival_ns - self.start_ns) * 1e-9
        if s.method == "two_way" and waited < s.one_way_after_s:
            return []
        placed = self.method == "one_way" and self._line is not None
        was = self.reliable
        self.method = "one_way"
        least = heapq.nlargest(2, (d for _, d in self._one_way))  # the least delayed two
        self.one_way_spacing_ns = least[0] - least[1] if len(least) == 2 else None
        self.reliable = (
            self.one_way_spacing_ns is not None
            and self.one_way_spacing_ns <= s.one_way_tolerance_s * 1e9
        )
        offset = least[0] + int(s.link_latency_s * 1e9)
        self._line = (float(offset), 0.0, arrival_ns)
        assumes = f"(assumes a link latency of {s.link_latency_s * 1e3:g} ms)"
        if not placed:
            return [
                f"tool clock: no clock reply, one-way offset {offset * 1e-6:+.1f} ms {assumes}"
                + ("" if self.reliable else f", not reliable until {self._floor_text()}")
            ]
        if self.reliable and not was:
            return [
                f"tool clock: one-way offset {offset * 1e-6:+.1f} ms reliable: {self._floor_text()}"
            ]
        if was and not self.reliable:
            return [f"tool clock: one-way estimate unreliable: {self._floor_text()}"]
        return []

    def _floor_text(self) -> str:
        """What the one-way estimate's reliability rests on, in words."""
        if self.one_way_spacing_ns is None:
            return "a second sample shows the floor of the link's delay"
        return (
            f"the two least delayed samples of the last minute are "
            f"{self.one_way_spacing_ns * 1e-6:.1f} ms apart (at most "
            f"{self.settings.one_way_tolerance_s * 1e3:g} ms: the floor of the link's delay)"
        )

    @property
    def placed(self) -> bool:
        """The offset has an estimate, reliable or not (a one-way one may be seconds off:
        fused sensing, which tolerates ``fusion_window_s``, may use it)."""
        return self._line is not None

    # estimate
    def offset_at(self, now_ns: int) -> float | None:
        """tool - controller [ns] at ``now_ns``, or None while unknown."""
        if self.settings.method == "none":
            return 0.0
        if self._line is None:
            return None
        at_ref, slope, ref = self._line
        return at_ref + slope * (now_ns - ref) * 1e-9

    @property
    def drift_ppm(self) -> float:
        return 0.0 if self._line is None else self._line[1] * 1e-3

    def to_controller(self, tool_ns: int, now_ns: int, rough: bool = False) -> int | None:
        """``tool_ns`` on the controller's clock while the estimate is reliable (``rough``:
        while there is one)."""
        offset = self.offset_at(now_ns) if self.reliable or rough else None
        return None if offset is None else tool_ns - round(offset)

    def summary(self, now_ns: int) -> dict[str, object]:
        offset = self.offset_at(now_ns)
        return {
            "method": self.method,
            "reliable": self.reliable,
            "offset_estimate_s": None if offset is None else offset * 1e-9,
            "drift_ppm": self.drift_ppm,
            "scatter_ms": self.scatter_ns * 1e-6,
            "probes_sent": self.probes_sent,
            "replies": self.replies,
            "replies_unmatched": self.replies_unmatched,
            "replies_conflicting": self.replies_conflicting,
            "replies_acausal": self.replies_acausal,
            "min_rtt_ms": None if self._min_rtt_ns is None else self._min_rtt_ns * 1e-6,
            "one_way_spacing_ms": (
                None if self.one_way_spacing_ns is None else self.one_way_spacing_ns * 1e-6
            ),
            "steps": self.steps,
        }
