"""The surface observer: the bit speed one delay ago from the top drive's own signals.

In the wave model of sec. 2 the up-going wave at the top is phi'(t) = (v - S / zeta) / 2 and
the down-going one psi'(t) = (v + S / zeta) / 2 (v string-top speed, S surface torque,
zeta = sqrt(I G J)).  The bit reflects what arrives: phi'(t) = z(t - tau) - b(t - tau), and
what arrives is what left the top tau earlier, b(t - tau) = psi'(t - 2 tau).  So

    z(t - tau) = phi'(t) + psi'(t - 2 tau)

from surface signals alone, exactly in the model (and in the plant emulator).  Its error
sources: a zeta estimate off by a factor scales the torque terms, (S(t - 2 tau) - S(t)) /
(2 zeta), which vanish in steady state (there z = v); a tau estimate off by d shifts psi' by
2 d, an error of about 2 d psi'' that also vanishes in steady state; distributed damping
along a real string (which the neutral model lacks) attenuates the waves on the way, so
the observer sees transients smaller than they are; a bias of the speed sensor passes
straight through (what ``fused`` sensing removes with the MWD).

Samples are pushed with the instant they were taken in on the controller's clock; the
observed z is kept in a :class:`~controller.delay_line.DelayLine` at bit time t - tau (less
the smoothing's lag), from which the controller reads z and z' like it reads the MWD's;
the value says which instant it describes when that is earlier than asked.
"""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import replace

from controller.delay_line import DelayedValue, DelayLine


class SurfaceObserver:
    def __init__(
        self,
        impedance: float,
        tau_s: float,
        window_s: float,
        horizon_s: float,
        smoothing_s: float = 0.0,
    ):
        self.impedance = impedance
        self.smoothing_ns = smoothing_s * 1e9
        self._smoothed: float | None = None
        self._last_bit_t: int | None = None
        self.tau_ns = round(tau_s * 1e9)
        self._t: deque[int] = deque()
        self._down: deque[float] = deque()
        self.line = DelayLine(horizon_s=horizon_s, window_s=window_s, max_extrapolation_s=0.05)

    def push(self, t_ns: int, surface_speed: float, surface_torque: float) -> None:
        """One surface sample taken at ``t_ns``."""
        if self._t and t_ns <= self._t[-1]:
            return
        up = 0.5 * (surface_speed - surface_torque / self.impedance)
        down = 0.5 * (surface_speed + surface_torque / self.impedance)
        self._t.append(t_ns)
        self._down.append(down)
        while self._t and self._t[0] < t_ns - 3 * self.tau_ns:
            self._t.popleft()
            self._down.popleft()
        back = self._down_at(t_ns - 2 * self.tau_ns)
        if back is not None:
            bit_t = t_ns - self.tau_ns
            smoothed = self._smooth(bit_t, up + back)
            # a first-order low-pass delays a slow signal by its time constant: the value
            # is the bit's at bit_t - smoothing, and is filed there
            self.line.push(bit_t - round(self.smoothing_ns), smoothed)
            self._last_bit_t = bit_t

    def _smooth(self, bit_t: int, z: float) -> float:
        """A first-order low-pass of ``smoothing_s``: a tau estimate off by d makes the
        observer's error at frequency f about 4 pi f d times the wave there."""
        if self._smoothed is None or self._last_bit_t is None or self.smoothing_ns <= 0.0:
            self._smoothed = z
            return z
        dt = bit_t - self._last_bit_t
        self._smoothed += (z - self._smoothed) * dt / (self.smoothing_ns + dt)
        return self._smoothed

    def _down_at(self, t_ns: int) -> float | None:
        """psi' at ``t_ns``, linear between samples; None before the history covers it."""
        times = self._t
        if not times or t_ns < times[0]:
            return None
        i = bisect.bisect_right(times, t_ns)
        if i >= len(times):
            return self._down[-1]
        t0, t1 = times[i - 1], times[i]
        w = (t_ns - t0) / (t1 - t0)
        return self._down[i - 1] + w * (self._down[i] - self._down[i - 1])

    @property
    def newest_ns(self) -> int | None:
        """The latest bit instant observed."""
        return self.line.newest_ns

    def evaluate(self, t_query_ns: int) -> DelayedValue:
        """z and z' at ``t_query_ns`` (bit time), or at the newest observed instant when that
        is earlier; ``t_ns`` says which."""
        newest = self.newest_ns
        if newest is not None:
            t_query_ns = min(t_query_ns, newest)
        return replace(self.line.evaluate(t_query_ns), t_ns=t_query_ns)
