"""Weight on bit as the second input: hold a request below the stick-slip floor.

The floor of :mod:`controller.floor` moves with the weight on bit: a request z_r is above
it while W <= W_max(z_r) = W (zeta + c_b) exp(d z_r) / (d T_w).  ``[wob] mode``:

* ``off``: the controller neither reads nor commands the WOB; the floor is worked at the
  WOB of the well it was told;
* ``advise``: it reads the drawworks' hook-load WOB (:class:`~rigkit.wire.DrawworksStatus`)
  and works the floor and the highest WOB at that WOB; it passes the driller's WOB
  setpoint on to the drawworks unchanged;
* ``command``: it commands the drawworks (:class:`~rigkit.wire.WobCommand`, under the top
  drive's lease) to

      W_c = clip(min(W_d, (1 - margin) W_max(z_r)), min_fraction W_d, W_d),

  moved at most ``rate_n_s``, W_d the driller's setpoint (``driller_wob_n``, then each
  ``wob_n`` action) and z_r the driller's request, or the request the law works to on
  its ramp when that is lower (the weight goes back on no faster than the speed allows).

  Dynamically, it gives the law no request below the floor at the WOB the drawworks holds
  now, z_floor(W / (1 - m)) with m the margin in force, and 1 rad/s above that while the
  WOB is still coming off (the weight first, then the speed), so the bit is not taken
  below the floor before the weight is off it (the request comes down slower near the
  floor in every mode: :func:`controller.floor.approach_share`); and the WOB is held
  ``approach_margin`` below W_max, not ``margin``, until the bit has stayed within 5 % of
  the request for ``settle_s`` (settled, until the request changes), then let back up
  slowly: near the floor the
  bit's own damping zeta + T'(z) is nearly nil, and a weight put back fast stalls it.  The
  command rises at ``rate_n_s`` times the same share as the request's ramp, at the
  request the law works to (all of it 2 rad/s or more above the floor at the WOB held),
  so once the request allows it W_c is back at W_d in seconds.

A drawworks that stops answering (no status for ``answer_timeout_s``, or its WOB more than
``answer_tolerance`` W_d away from the command for that long) is an event: the command goes
back to the driller's setpoint and the speed law works on its own, until the driller sets
the WOB again (a ``wob_n`` action: a person looks at the drawworks first).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from controller.floor import (
    FrictionEstimate,
    approach_share,
    at_weight_on_bit,
    max_wob_for_request,
    stick_slip_floor,
)
from rigkit.events import Event, EventKind
from rigkit.ramp import toward
from rigkit.settings import Settings, setting

WOB_MODES = ("off", "advise", "command")
SETTLE_BAND = 0.05
WOB_SETTLED = 0.02  # the WOB within this share of the driller's of where it goes
WAIT_ABOVE_FLOOR_RAD_S = 1.0  # the request waits this far above the floor meanwhile
MAX_WOB_N = 5e6


def driller_wob_refusal(wob_n: float, mode: str) -> str | None:
    """Why the driller's WOB setpoint ``wob_n`` cannot be taken under ``[wob] mode``, or
    None (the loop's rule, and every HMI's before it queues the action)."""
    if mode == "off":
        return "[wob] mode is off"
    if not (math.isfinite(wob_n) and 0.0 < wob_n <= MAX_WOB_N):
        return f"outside (0, {MAX_WOB_N:g}] N"
    return None


@dataclass(frozen=True)
class WobSettings(Settings):
    """The controller's ``[wob]`` table."""

    SECTION = "wob"

    mode: str = setting(
        "off",
        choices=WOB_MODES,
        help="off; advise: the floor at the drawworks' WOB; command: the WOB as a second input",
    )
    min_fraction: float = setting(
        0.3, gt=0.0, le=1.0, help="the lowest WOB commanded, as a fraction of the driller's"
    )
    rate_n_s: float = setting(
        5_000.0, unit="N/s", gt=0.0, le=1e6, help="the fastest the WOB command moves"
    )
    margin: float = setting(
        0.07, ge=0.0, lt=0.5, help="the WOB is held this fraction below the highest WOB"
    )
    approach_margin: float = setting(
        0.2,
        ge=0.0,
        lt=0.9,
        help="and this far below until the bit has settled on the request (it undershoots)",
    )
    memory_s: float = setting(
        10.0, unit="s", ge=0.0, le=600.0, help="the WOB is held for the lowest bit speed this long"
    )
    settle_s: float = setting(
        5.0, unit="s", ge=0.0, le=600.0, help="settled: the bit within 5 % of the request this long"
    )

    driller_wob_n: float = setting(
        -1.0,
        unit="N",
        ge=-1.0,
        le=MAX_WOB_N,
        help="the driller's WOB at first; < 0: the well's",
    )
    answer_timeout_s: float = setting(
        10.0,
        unit="s",
        gt=0.0,
        le=600.0,
        help="a drawworks not following this long is not answering",
    )
    answer_tolerance: float = setting(
        0.1, gt=0.0, le=1.0, help="following: within this fraction of the driller's WOB"
    )


class WobAssist:
    """The WOB command and the law's lowest request, period by period."""

    def __init__(self, settings: WobSettings, told_wob_n: float):
        self.settings = settings
        self.driller = settings.driller_wob_n if settings.driller_wob_n >= 0 else told_wob_n
        self.command = self.driller
        self.measured: float | None = None  # the drawworks' hook-load WOB
        self.measured_ns: int | None = None
        self.answering = True
        self._off_since_ns: int | None = None  # the drawworks not following since
        self.commands_sent = 0
        self.lowest_command = self.command
        self.margin = settings.approach_margin  # in force: the deeper one until settled
        self.target = self.command  # where the command is going
        self._settled_since_ns: int | None = None  # the bit within the band since
        self._settled_request = math.nan  # the request the bit settles on
        self._latched = False  # settled on it
        self._lowest: deque[tuple[int, float]] = deque()  # (t, z): the sliding minimum

    @property
    def mode(self) -> str:
        return self.settings.mode

    @property
    def commanding(self) -> bool:
        """The WOB is the controller's second input now."""
        return self.mode == "command" and self.answering

    def weight_on_bit(self) -> float:
        """The WOB the floor is worked at: the drawworks', once it has said, else the
        driller's setpoint."""
        return self.driller if self.measured is None else self.measured

    def observe(self, weight_on_bit: float, now_ns: int) -> None:
        """The drawworks' status: the WOB it holds."""
        if math.isfinite(weight_on_bit) and 0.0 <= weight_on_bit <= MAX_WOB_N:
            self.measured, self.measured_ns = weight_on_bit, now_ns

    def set_driller(self, wob_n: float) -> list[str]:
        """The driller's own WOB setpoint (a ``wob_n`` action)."""
        why = driller_wob_refusal(wob_n, self.mode)
        if why is not None:
            return [Event(f"operator: refused WOB {wob_n!r} N: {why}", EventKind.REFUSED)]
        self.driller = wob_n
        events: list[str] = [Event(f"operator: WOB {wob_n:g} N", EventKind.OPERATOR)]
        if self.mode == "command" and not self.answering:
            self.answering, self._off_since_ns = True, None
            events.append(Event("the WOB commanded again", EventKind.FALLBACK))
        return events

    def update(
        self,
        now_ns: int,
        dt: float,
        friction: FrictionEstimate,
        impedance: float,
        request: float,
        settled: bool = True,
        applied: float | None = None,
    ) -> list[str]:
        """The command of this period, from the friction the controller knows at the WOB
        the drawworks holds (``friction``), the string's impedance, the driller's request,
        whether the bit has settled, and the request the law works to now (``applied``,
        on its ramp: the WOB is never more than it allows)."""
        if self.mode == "off":
            return []
        events = self._check_answer(now_ns)
        if not self.commanding:  # the driller's own, as the driller set it
            self.command = self.target = self.driller
            return events
        self.margin = self.settings.margin if settled else self.settings.approach_margin
        speed = request if applied is None else min(request, applied)
        held_for = speed
        if self._lowest and not settled:  # settled: the weight held still
            held_for = min(speed, self._lowest[0][1])
        allowed = (1.0 - self.margin) * max_wob_for_request(friction, impedance, held_for)
        self.target = max(min(self.driller, allowed), self.settings.min_fraction * self.driller)
        step = self.settings.rate_n_s * dt
        if self.target > self.command:
            step *= approach_share(speed, stick_slip_floor(friction, impedance))
        self.command = toward(self.command, self.target, step)
        self.lowest_command = min(self.lowest_command, self.command)
        return events

    def observe_bit(self, now_ns: int, bit_speed: float) -> None:
        """The bit speed the law has fed back: until the bit has settled, the lowest of the
        last ``memory_s`` holds the WOB down (a bit that dips, undershoots or swings on the
        way in is given more damping); settled, the weight is held still, for every change
        of WOB moves the torque on bit, and (9) turns that into bit-bounce."""
        if not math.isfinite(bit_speed):
            return
        lowest = self._lowest
        while lowest and lowest[-1][1] >= bit_speed:
            lowest.pop()
        lowest.append((now_ns, bit_speed))
        while now_ns - lowest[0][0] > self.settings.memory_s * 1e9:
            lowest.popleft()

    def lowest_request(self, friction: FrictionEstimate, impedance: float) -> float:
        """The lowest request the law is given while the WOB is commanded: the floor at
        the WOB held now, with the margin in force (0 when not commanding)."""
        if not self.commanding:
            return 0.0
        wob = self.weight_on_bit() / (1.0 - self.margin)
        floor = stick_slip_floor(at_weight_on_bit(friction, wob), impedance)
        coming_off = self.weight_on_bit() > self.target + WOB_SETTLED * self.driller
        return floor + WAIT_ABOVE_FLOOR_RAD_S if coming_off and floor > 0.0 else floor

    def settled(self, now_ns: int, bit_speed: float, request: float, arrived: bool) -> bool:
        """Whether the bit has settled on the driller's request: the law's request there
        (``arrived``) and the bit within 5 % of it for ``settle_s``; once settled, it stays
        so until the driller changes the request (the weight let back on moves the bit a
        little, and must not take itself off again)."""
        if request != self._settled_request:
            self._settled_request, self._settled_since_ns, self._latched = request, None, False
        if self._latched:
            return True
        inside = math.isfinite(bit_speed) and abs(bit_speed - request) <= SETTLE_BAND * request
        inside = inside and arrived
        if not inside:
            self._settled_since_ns = None
            return False
        if self._settled_since_ns is None:
            self._settled_since_ns = now_ns
        self._latched = now_ns - self._settled_since_ns >= self.settings.settle_s * 1e9
        return self._latched

    def _check_answer(self, now_ns: int) -> list[str]:
        if self.mode != "command" or not self.answering:
            return []
        s = self.settings
        silent = self.measured_ns is None or now_ns - self.measured_ns > s.answer_timeout_s * 1e9
        off = silent or abs(self.weight_on_bit() - self.command) > s.answer_tolerance * self.driller
        if not off:
            self._off_since_ns = None
            return []
        if self._off_since_ns is None:
            self._off_since_ns = now_ns
        if now_ns - self._off_since_ns <= s.answer_timeout_s * 1e9:
            return []
        self.answering = False
        self.command = self.target = self.driller
        why = "no status" if silent else f"its WOB {self.weight_on_bit():g} N"
        return [
            Event(
                f"drawworks not answering ({why}): the WOB back to the driller's "
                f"{self.driller:g} N, the speed law on its own until the driller sets "
                "the WOB again",
                EventKind.FALLBACK,
            )
        ]

    def stats(self) -> dict[str, object]:
        return {
            "mode": self.mode,
            "command_n": self.command,
            "lowest_command_n": self.lowest_command,
            "driller_n": self.driller,
            "measured_n": self.measured,
            "answering": self.answering,
            "commands_sent": self.commands_sent,
        }
