"""Emulated MWD tool: samples the bit downhole and sends it up a slow, lossy telemetry link.

Each sample is taken on the plant's step at ``sample_rate_hz``, gets Gaussian noise,
is quantised as the DBC says (0.005 rad/s), and is delivered after ``latency_s`` plus a
uniform jitter of +-``jitter_s`` (never before it was taken), so jitter also reorders
samples.  Samples are lost independently with probability ``dropout`` and in bursts
(a burst starts with probability ``burst_probability`` per sample and lasts
``burst_length`` samples).  Everything is seeded.

The tool has its own clock: tool time = t + ``clock_offset_s`` + ``clock_drift_ppm`` 1e-6 t,
plus ``clock_step_s`` from ``clock_step_at_s`` on (a step fault); samples are stamped with
it.  It answers the controller's clock probes (:mod:`controller.clock_sync`): a probe sent
at t1 reaches the tool ``downlink_latency_s`` later (< 0: the uplink's ``latency_s``), which
stamps it with its clock and sends the reply up like a sample (latency and jitter).

Profiles (``[mwd] profile``, every key overridable in the same table): ``wired_pipe``
(the defaults: 200 Hz, 20 ms), ``mud_pulse`` (a value every 2-10 s, 3-20 s late and in
order, quantised to 0.1 rad/s, 5 % lost, no clock exchange: mud pulse has no fast
downlink), ``memory`` (nothing in real time; the tool's log, every sample at 200 Hz on the
tool's clock, is written at the end of the run for review) and ``none`` (no tool).
"""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from rigkit.settings import MAX_DURATION_S, MAX_SEED, Settings, require, setting
from rigkit.transport.links import LINKS
from rigkit.wire import BitMeasurement, ClockReply

BIT_SPEED_RESOLUTION = 0.005  # rad/s, the DBC's BitSpeed factor


PROFILES: dict[str, dict[str, Any]] = {
    "wired_pipe": {},
    "mud_pulse": {
        "sample_rate_hz": 1.0 / 6.0,
        "period_spread_s": 4.0,
        "latency_s": 11.5,
        "jitter_s": 8.5,
        "in_order": True,
        "quantum_rad_s": 0.1,
        "dropout": 0.05,
        "answers_probes": False,
    },
    "memory": {"realtime": False, "keeps_log": True},
    "none": {"realtime": False},
}
MAX_LATENCY_S = 120.0


@dataclass(frozen=True)
class MwdSettings(Settings):
    SECTION = "mwd"
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = PROFILES

    profile: str = setting(
        "wired_pipe",
        choices=tuple(PROFILES),
        help="the tool and its telemetry; every key below may override the profile's",
    )
    transport: str = setting("can", choices=lambda: tuple(LINKS), help="the MWD link by name")
    sample_rate_hz: float = setting(
        200.0, unit="Hz", ge=1e-3, le=5000.0, help="bit-speed samples (1e-3: mud pulse)"
    )
    latency_s: float = setting(
        0.02, unit="s", ge=0.0, le=MAX_LATENCY_S, help="from the sample to its delivery"
    )
    jitter_s: float = setting(
        0.0, unit="s", ge=0.0, le=MAX_LATENCY_S, help="uniform +- on the latency (reorders)"
    )
    noise_rad_s: float = setting(0.0, unit="rad/s", ge=0.0, le=100.0, help="Gaussian, 1 sigma")
    dropout: float = setting(0.0, ge=0.0, lt=1.0, help="probability that a sample is lost")
    burst_probability: float = setting(
        0.0, ge=0.0, lt=1.0, help="probability per sample that a burst of losses starts"
    )
    burst_length: int = setting(0, ge=0, le=1_000_000, help="samples lost in a burst")
    loads_every: int = setting(
        10, ge=1, le=1_000_000, help="the torque/WOB frame goes with every n-th sample"
    )
    seed: int = setting(0, ge=0, le=MAX_SEED, help="seed of noise, jitter and losses")
    clock_offset_s: float = setting(
        0.0, unit="s", ge=-3600.0, le=3600.0, help="the tool's clock ahead of the plant's"
    )
    clock_drift_ppm: float = setting(
        0.0, unit="ppm", ge=-1000.0, le=1000.0, help="the tool's clock runs fast by this"
    )
    clock_step_s: float = setting(
        0.0, unit="s", ge=-3600.0, le=3600.0, help="a step of the tool's clock (a fault)"
    )
    clock_step_at_s: float = setting(
        -1.0, unit="s", ge=-1.0, le=MAX_DURATION_S, help="when it steps; < 0: no step"
    )
    downlink_latency_s: float = setting(
        -1.0, unit="s", ge=-1.0, le=MAX_LATENCY_S, help="a probe's way down; < 0: latency_s"
    )
    answers_probes: bool = setting(True, help="the tool answers the controller's clock probes")
    period_spread_s: float = setting(
        0.0, unit="s", ge=0.0, help="each sample interval uniform in the period +- this"
    )
    in_order: bool = setting(False, help="a serial channel (mud pulse) delivers in the order sent")
    quantum_rad_s: float = setting(
        BIT_SPEED_RESOLUTION, unit="rad/s", ge=BIT_SPEED_RESOLUTION, le=10.0, help="quantisation"
    )
    realtime: bool = setting(True, help="False: nothing is sent (memory, none)")
    keeps_log: bool = setting(False, help="memory mode: every sample logged for the end of the run")

    def validate(self) -> None:
        require(
            self.period_spread_s <= 0.99 / self.sample_rate_hz,
            f"mwd.period_spread_s: must lie in [0, 0.99 / sample_rate_hz = "
            f"{0.99 / self.sample_rate_hz:g}] s, got {self.period_spread_s!r}",
        )

    @property
    def downlink_s(self) -> float:
        return self.latency_s if self.downlink_latency_s < 0 else self.downlink_latency_s


class MwdTool:
    def __init__(self, settings: MwdSettings, epoch_ns: int = 0):
        self.settings = settings
        self.epoch_ns = epoch_ns
        self.period_ns = round(1e9 / settings.sample_rate_hz)
        self._next_sample_ns = 0
        self._rng = random.Random(settings.seed)
        # replies draw their jitter apart: when a probe is taken must not shift the samples'
        self._reply_rng = random.Random(settings.seed + 1_000_003)
        self._in_flight: list[tuple[int, int, BitMeasurement | ClockReply]] = []
        self._order = 0
        self.probes_answered = 0
        self._burst_left = 0
        self._last_deliver = 0
        self.log: list[tuple[int, float]] = []  # (tool ns, bit speed): memory mode
        self.seq = 0
        self.sampled = 0
        self.lost = 0

    def observe(
        self, t_ns: int, bit_speed: float, torque_on_bit: float, weight_on_bit: float
    ) -> None:
        """Called on every plant step at emulation time ``t_ns`` (from the run's start)."""
        s, rng = self.settings, self._rng
        if t_ns < self._next_sample_ns or not (s.realtime or s.keeps_log):
            return
        period = self.period_ns
        if s.period_spread_s > 0:
            period += int(rng.uniform(-s.period_spread_s, s.period_spread_s) * 1e9)
        self._next_sample_ns += period
        if self._next_sample_ns <= t_ns:
            self._next_sample_ns = t_ns + period
        self.seq += 1
        self.sampled += 1
        if s.keeps_log:
            self.log.append((self.tool_ns(t_ns), bit_speed))
        if not s.realtime:
            return
        if self._burst_left > 0:
            self._burst_left -= 1
            self.lost += 1
            return
        if s.burst_length > 0 and rng.random() < s.burst_probability:
            self._burst_left = s.burst_length - 1
            self.lost += 1
            return
        if rng.random() < s.dropout:
            self.lost += 1
            return
        z = bit_speed + (rng.gauss(0.0, s.noise_rad_s) if s.noise_rad_s > 0 else 0.0)
        z = round(z / s.quantum_rad_s) * s.quantum_rad_s
        m = BitMeasurement(self.tool_ns(t_ns), self.seq, z, torque_on_bit, weight_on_bit)
        self._send_up(t_ns, m, rng)

    def observe_block(
        self, t_ns: np.ndarray, bit_speed: np.ndarray, torque_on_bit: np.ndarray, weight: float
    ) -> None:
        """:meth:`observe` on each of a block of plant steps (times ascending), calling it
        only at the steps it samples, which is the same as calling it on every one."""
        s = self.settings
        if not (s.realtime or s.keeps_log):
            return
        i, n = 0, t_ns.shape[0]
        while i < n:
            i += int(np.searchsorted(t_ns[i:], self._next_sample_ns, side="left"))
            if i >= n:
                return
            self.observe(int(t_ns[i]), float(bit_speed[i]), float(torque_on_bit[i]), weight)
            i += 1

    def _send_up(self, t_ns: int, item: BitMeasurement | ClockReply, rng: random.Random) -> None:
        s = self.settings
        delay = s.latency_s + (rng.uniform(-s.jitter_s, s.jitter_s) if s.jitter_s > 0 else 0.0)
        self._order += 1
        deliver = t_ns + max(0, int(delay * 1e9))
        if s.in_order:
            deliver = max(deliver, self._last_deliver)
            self._last_deliver = deliver
        heapq.heappush(self._in_flight, (deliver, self._order, item))

    def tool_ns(self, t_ns: int) -> int:
        """The tool's clock at emulation time ``t_ns``."""
        s = self.settings
        t = t_ns * 1e-9
        shift = s.clock_offset_s + s.clock_drift_ppm * 1e-6 * t
        if 0.0 <= s.clock_step_at_s <= t:
            shift += s.clock_step_s
        return self.epoch_ns + t_ns + round(shift * 1e9)

    def probe(self, sent_ns: int, probe_id: int) -> None:
        """A clock probe sent at ``sent_ns`` (emulation time): reply with the tool's clock
        at its arrival downhole."""
        if not (self.settings.answers_probes and self.settings.realtime):
            return
        arrival = sent_ns + int(self.settings.downlink_s * 1e9)
        self.probes_answered += 1
        self._send_up(arrival, ClockReply(self.tool_ns(arrival), probe_id), self._reply_rng)

    def due(self, t_ns: int) -> list[BitMeasurement | ClockReply]:
        """Samples whose delivery time has come, in delivery order."""
        out = []
        while self._in_flight and self._in_flight[0][0] <= t_ns:
            out.append(heapq.heappop(self._in_flight)[2])
        return out
