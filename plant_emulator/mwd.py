"""Emulated MWD tool: samples the bit downhole and sends it up a slow, lossy telemetry link.

Each sample is taken on the plant's step at ``sample_rate_hz``, gets Gaussian noise,
is quantised as the DBC says (0.005 rad/s), and is delivered after ``latency_s`` plus a
uniform jitter of +-``jitter_s`` (never before it was taken), so jitter also reorders
samples.  Samples are lost independently with probability ``dropout`` and in bursts
(a burst starts with probability ``burst_probability`` per sample and lasts
``burst_length`` samples).  Everything is seeded.
"""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass

from controller.settings import require
from controller.transport.links import LINKS
from controller.wire import BitMeasurement

BIT_SPEED_RESOLUTION = 0.005  # rad/s, the DBC's BitSpeed factor


@dataclass(frozen=True)
class MwdSettings:
    transport: str = "can"
    sample_rate_hz: float = 200.0
    latency_s: float = 0.02
    jitter_s: float = 0.0
    noise_rad_s: float = 0.0
    dropout: float = 0.0
    burst_probability: float = 0.0
    burst_length: int = 0
    loads_every: int = 10  # the torque/WOB frame goes with every n-th sample
    seed: int = 0

    def __post_init__(self) -> None:
        require(
            self.transport in LINKS, f"mwd.transport: one of {tuple(LINKS)}, got {self.transport!r}"
        )
        require(0 < self.sample_rate_hz <= 5000, "mwd.sample_rate_hz: must lie in (0, 5000]")
        require(self.latency_s >= 0 and self.jitter_s >= 0, "mwd.latency_s, jitter_s: >= 0")
        require(self.noise_rad_s >= 0, "mwd.noise_rad_s: must be >= 0")
        require(0 <= self.dropout < 1, "mwd.dropout: must lie in [0, 1)")
        require(0 <= self.burst_probability < 1, "mwd.burst_probability: must lie in [0, 1)")
        require(self.burst_length >= 0, "mwd.burst_length: must be >= 0")
        require(self.loads_every >= 1, "mwd.loads_every: must be >= 1")


class MwdTool:
    def __init__(self, settings: MwdSettings, epoch_ns: int = 0):
        self.settings = settings
        self.epoch_ns = epoch_ns
        self.period_ns = round(1e9 / settings.sample_rate_hz)
        self._next_sample_ns = 0
        self._rng = random.Random(settings.seed)
        self._in_flight: list[tuple[int, int, BitMeasurement]] = []
        self._burst_left = 0
        self.seq = 0
        self.sampled = 0
        self.lost = 0

    def observe(
        self, t_ns: int, bit_speed: float, torque_on_bit: float, weight_on_bit: float
    ) -> None:
        """Called on every plant step at emulation time ``t_ns`` (from the run's start)."""
        if t_ns < self._next_sample_ns:
            return
        self._next_sample_ns += self.period_ns
        if self._next_sample_ns <= t_ns:
            self._next_sample_ns = t_ns + self.period_ns
        s, rng = self.settings, self._rng
        self.seq += 1
        self.sampled += 1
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
        z = round(z / BIT_SPEED_RESOLUTION) * BIT_SPEED_RESOLUTION
        delay = s.latency_s + (rng.uniform(-s.jitter_s, s.jitter_s) if s.jitter_s > 0 else 0.0)
        deliver = t_ns + max(0, int(delay * 1e9))
        m = BitMeasurement(self.epoch_ns + t_ns, self.seq, z, torque_on_bit, weight_on_bit)
        heapq.heappush(self._in_flight, (deliver, self.seq, m))

    def due(self, t_ns: int) -> list[BitMeasurement]:
        """Samples whose delivery time has come, in delivery order."""
        out = []
        while self._in_flight and self._in_flight[0][0] <= t_ns:
            out.append(heapq.heappop(self._in_flight)[2])
        return out
