"""The top-drive gateway's command gate: one authenticated writer at a time, and a deadman.

Every :class:`~rigkit.wire.TopDriveCommand` carries its writer's id, the epoch of the
writer's run, a sequence number and a tag, the writer's signature of all of it
(:mod:`rigkit.command_auth`).  The gate admits commands from one (writer, epoch), the
lease holder, in increasing ``seq``; it refuses, counts and reports

* ``not_allowed``: a writer outside ``allowed_writers`` (when that list is set);
* ``unknown_writer``: a writer ``writer_keys`` names no key for;
* ``bad_signature``: a tag the writer's key does not give (a forged, altered or unsigned
  command: a writer id and epoch copied off the lease key are worth nothing);
* ``out_of_range``: a speed outside ``[min_speed, max_speed]`` of the drive;
* ``replayed``: the holder's ``seq`` not above the last admitted one (a duplicate, a
  reordered or a replayed command), or an epoch older than one the writer has held (a
  recording of an earlier run);
* ``seq_jump``: the holder's ``seq`` more than ``seq_window`` ahead of the last admitted
  one (no single frame may move the counter out of the writer's reach);
* ``lease_held``: another writer, or another run of the same writer, while the holder's
  last command is younger than ``lease_s``.

When the holder has been silent for ``lease_s``, the next writer takes the lease (an
event says who took it from whom).  Once commands have started, a silence of
``deadman_s`` starts the deadman: the drive's target ramps at ``safe_ramp_rad_s2`` to
``safe_speed`` (the speed the drive's own control held before the controller engaged,
by default) and stays there until the holder, or the next writer, commands again.

A :class:`~rigkit.wire.WobCommand` to the drawworks passes the same checks, except that it
never takes the lease: only the writer and epoch that hold the top drive command the WOB
(``lease_held`` otherwise, and while the deadman runs), both its WOBs within the
drawworks' range (``out_of_range``), its own ``seq`` increasing (``replayed``,
``seq_jump``).  Its refusals are counted apart (``wob_refused``).

What it admits, it hands on rate-limited as the controller's own limiter does: at most
``max_command_rate_rad_s2`` times the time since the last command it applied (one
control period at least, and exactly one for a writer's first), from the drive's present
target, so no writer, however it got the lease, steps the drive.  The default is the
drive's own acceleration, above the controller's limit: a sound controller is never
limited here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from rigkit.command_auth import WriterKeys, authentic
from rigkit.ramp import toward
from rigkit.settings import MAX_ACCELERATION, Settings, Spec, require, setting
from rigkit.wire import (
    LEASE_DEADMAN,
    LEASE_FREE,
    LEASE_HELD,
    TopDriveCommand,
    TopDriveLease,
    WobCommand,
)

REFUSALS = (
    "not_allowed",
    "unknown_writer",
    "bad_signature",
    "out_of_range",
    "replayed",
    "seq_jump",
    "lease_held",
)
MAX_WRITER = 2**32 - 1
MIN_LEASE_S = 0.05  # a lease or deadman shorter hands the drive over between two commands


@dataclass(frozen=True)
class GatewaySettings(Settings):
    """The plant's ``[gateway]`` table."""

    SECTION = "gateway"

    lease_s: float = setting(
        1.0,
        unit="s",
        ge=MIN_LEASE_S,
        le=60.0,
        help="a writer silent this long loses the drive (at least 3 control periods)",
    )
    deadman_s: float = setting(
        2.0,
        unit="s",
        ge=MIN_LEASE_S,
        le=60.0,
        help="no command this long: the drive ramps to the safe speed (rides a restart; "
        "at least the lease)",
    )
    safe_speed: float = setting(
        -1.0, unit="rad/s", ge=-1.0, le=300.0, help="< 0: the scenario's omega0"
    )
    safe_ramp_rad_s2: float = setting(
        2.0, unit="rad/s^2", gt=0.0, le=100.0, help="the deadman's ramp to the safe speed"
    )
    max_command_rate_rad_s2: float = setting(
        80.0,
        unit="rad/s^2",
        gt=0.0,
        le=MAX_ACCELERATION,
        help="the fastest an admitted command may move the drive's target",
    )
    allowed_writers: list[int] = setting(
        help="writer ids that may hold the drive; empty: any",
        items=Spec(ge=0, le=MAX_WRITER),
        factory=list,
    )
    writer_keys: dict[str, str] = setting(
        help="writer id = the key file its commands are checked against (0600, "
        "stickslip writer-key FILE); empty: the bench's shared key for every writer",
        factory=dict,
    )
    seq_window: int = setting(
        100_000,
        ge=1,
        le=2**32,
        help="the furthest ahead of the holder's last admitted command a seq may be",
    )

    def validate(self) -> None:
        for writer, path in self.writer_keys.items():
            require(
                writer.isdigit() and 1 <= int(writer) <= MAX_WRITER,
                f"gateway.writer_keys: a writer id from 1 to {MAX_WRITER}, got {writer!r}",
            )
            require(bool(path), f"gateway.writer_keys.{writer}: a key file, got an empty path")
        require(
            self.deadman_s >= self.lease_s,
            f"gateway.deadman_s: must be at least gateway.lease_s ({self.lease_s:g} s), "
            f"got {self.deadman_s:g}: the deadman would stop a drive whose writer holds it",
        )

    def key_files(self) -> dict[int, str]:
        """``writer_keys`` by writer id."""
        return {int(w): p for w, p in self.writer_keys.items()}


class CommandGate:
    """Who may drive the top drive, and what it does when nobody does; see the module doc."""

    def __init__(
        self,
        settings: GatewaySettings,
        keys: WriterKeys,
        safe_speed: float,
        lo: float,
        hi: float,
        period_s: float = 0.005,
    ):
        self.settings = settings
        self.keys = keys
        self.newest_epoch: dict[int, int] = {}  # per writer, the newest epoch it has held
        self.period_s = period_s
        self.rate_limited = 0
        self._applied: tuple[tuple[int, int], int] | None = None  # (writer, epoch), t_ns
        self.safe_speed = settings.safe_speed if settings.safe_speed >= 0 else safe_speed
        self.lo, self.hi = lo, hi
        self.holder: tuple[int, int] | None = None
        self.last_seq = -1
        self.last_admit_ns: int | None = None
        self.refused = dict.fromkeys(REFUSALS, 0)
        self.wob_refused = dict.fromkeys(REFUSALS, 0)
        self.last_wob_seq: tuple[tuple[int, int], int] | None = None  # the holder's, its seq
        self.last_wob_admit_ns: int | None = None
        self.takeovers = 0
        self.deadman_active = False
        self.deadman_count = 0
        self._reported: set[tuple[int, int, str]] = set()

    def admit(
        self, cmd: TopDriveCommand, now_ns: int, body: bytes | None = None
    ) -> tuple[bool, list[str]]:
        """Whether ``cmd`` (received as ``body`` and its tag) may drive the top drive at
        ``now_ns``, and the events it raises."""
        reason, events = self._refusal(cmd, now_ns, body)
        if reason is not None:
            self.refused[reason] += 1
            if self._first_report(cmd, reason):
                events.append(
                    f"command refused ({reason}) from writer {cmd.writer} epoch {cmd.epoch}"
                    + self._holder_text()
                )
            return False, events
        self.last_seq = cmd.seq
        self.last_admit_ns = now_ns
        if self.deadman_active:
            self.deadman_active = False
            events.append(f"deadman released by writer {cmd.writer}")
        return True, events

    def admit_wob(
        self, cmd: WobCommand, now_ns: int, body: bytes | None, in_range: Callable[[float], bool]
    ) -> tuple[bool, list[str]]:
        """Whether the WOB command ``cmd`` may set the drawworks at ``now_ns``
        (``in_range``: whether the drawworks holds a WOB), and the events it raises."""
        reason = self._wob_refusal(cmd, now_ns, body, in_range)
        if reason is None:
            self.last_wob_seq = ((cmd.writer, cmd.epoch), cmd.seq)
            self.last_wob_admit_ns = now_ns
            return True, []
        self.wob_refused[reason] += 1
        if not self._first_report(cmd, f"wob {reason}"):
            return False, []
        return False, [
            f"WOB command refused ({reason}) from writer {cmd.writer} epoch {cmd.epoch}"
            + self._holder_text()
        ]

    def _wob_refusal(
        self, cmd: WobCommand, now_ns: int, body: bytes | None, in_range: Callable[[float], bool]
    ) -> str | None:
        identity = self._identity_refusal(cmd, body)
        if identity is not None:
            return identity
        if not (in_range(cmd.weight_on_bit) and in_range(cmd.driller_weight_on_bit)):
            return "out_of_range"
        me = (cmd.writer, cmd.epoch)
        if self.holder != me or self.deadman_active or self._expired(now_ns):
            return "lease_held"
        if self.last_wob_seq is not None and self.last_wob_seq[0] == me:
            return self._order_refusal(cmd.seq, self.last_wob_seq[1])
        return None

    def wob_writer_silent(self, now_ns: int) -> bool:
        """The writer of the drawworks has had no WOB command admitted for ``deadman_s``
        (or none yet), or the deadman runs: the drawworks goes back to the driller's."""
        last = self.last_wob_admit_ns
        silent = last is None or now_ns - last > self.settings.deadman_s * 1e9
        return self.deadman_active or silent

    def limited(self, cmd: TopDriveCommand, target: float, now_ns: int) -> tuple[float, list[str]]:
        """The admitted ``cmd``'s speed as the drive takes it, moved from its present
        ``target`` at most ``max_command_rate_rad_s2`` over the time since the last
        command applied (see the module's docstring); an event the first time a writer's
        epoch is limited."""
        me = (cmd.writer, cmd.epoch)
        dt = self.period_s
        if self._applied is not None and self._applied[0] == me:
            dt = max((now_ns - self._applied[1]) * 1e-9, self.period_s)
        self._applied = (me, now_ns)
        omega = toward(target, cmd.omega, self.settings.max_command_rate_rad_s2 * dt)
        if omega == cmd.omega:
            return omega, []
        self.rate_limited += 1
        if not self._first_report(cmd, "rate"):
            return omega, []
        return omega, [
            f"command rate limited: writer {cmd.writer} epoch {cmd.epoch} asked "
            f"{cmd.omega:g} rad/s from {target:g}; at most "
            f"{self.settings.max_command_rate_rad_s2:g} rad/s^2"
        ]

    def _first_report(self, cmd: TopDriveCommand | WobCommand, what: str) -> bool:
        """Whether this is the first ``what`` of the writer's run (one event each)."""
        key = (cmd.writer, cmd.epoch, what)
        first = key not in self._reported
        self._reported.add(key)
        return first

    def _holder_text(self) -> str:
        return "" if self.holder is None else f"; held by {self.holder[0]} epoch {self.holder[1]}"

    def _refusal(
        self, cmd: TopDriveCommand, now_ns: int, body: bytes | None
    ) -> tuple[str | None, list[str]]:
        identity = self._identity_refusal(cmd, body)
        if identity is not None:
            return identity, []
        if not self.lo <= cmd.omega <= self.hi:
            return "out_of_range", []
        me = (cmd.writer, cmd.epoch)
        if self.holder == me:
            return self._order_refusal(cmd.seq, self.last_seq), []
        if cmd.epoch < self.newest_epoch.get(cmd.writer, cmd.epoch):
            return "replayed", []
        if self.holder is not None and not self._expired(now_ns):
            return "lease_held", []
        self.newest_epoch[cmd.writer] = cmd.epoch
        events = [f"writer {cmd.writer} epoch {cmd.epoch} holds the top drive"]
        if self.holder is not None and self.last_admit_ns is not None:
            self.takeovers += 1
            silent = (now_ns - self.last_admit_ns) * 1e-9
            old_writer, old_epoch = self.holder
            events[0] += f", taken from {old_writer} epoch {old_epoch} (silent {silent:.2f} s)"
        self.holder, self.last_seq = me, -1
        return None, events

    def _identity_refusal(
        self, cmd: TopDriveCommand | WobCommand, body: bytes | None
    ) -> str | None:
        """Why the sender may not write at all: not allowed, no key, or a bad signature."""
        s = self.settings
        if s.allowed_writers and cmd.writer not in s.allowed_writers:
            return "not_allowed"
        key = self.keys.key_for(cmd.writer)
        if key is None:
            return "unknown_writer"
        if not authentic(cmd, key, body):
            return "bad_signature"
        return None

    def _order_refusal(self, seq: int, last: int) -> str | None:
        """The holder's ``seq`` against its ``last`` admitted: not above it, or too far."""
        if seq <= last:
            return "replayed"
        return "seq_jump" if seq - last > self.settings.seq_window else None

    def _expired(self, now_ns: int) -> bool:
        last = self.last_admit_ns
        return last is None or now_ns - last > self.settings.lease_s * 1e9

    def deadman(self, now_ns: int) -> list[str]:
        """Call every plant step: starts the deadman once the holder is silent too long."""
        last = self.last_admit_ns
        if self.deadman_active or last is None:
            return []
        if now_ns - last <= self.settings.deadman_s * 1e9:
            return []
        self.deadman_active = True
        self.deadman_count += 1
        silent = (now_ns - last) * 1e-9
        return [f"deadman: no command for {silent:.2f} s, ramping to {self.safe_speed:g} rad/s"]

    def ramp(self, target: float, dt: float) -> float:
        """The deadman's next target from ``target``: towards the safe speed."""
        return toward(target, self.safe_speed, self.settings.safe_ramp_rad_s2 * dt)

    def status(self, now_ns: int) -> TopDriveLease:
        writer, epoch = self.holder or (0, 0)
        if self.deadman_active:
            state = LEASE_DEADMAN
        elif self.holder is None or self._expired(now_ns):
            state = LEASE_FREE
        else:
            state = LEASE_HELD
        return TopDriveLease(now_ns, writer, epoch, state, sum(self.refused.values()))

    def stats(self) -> dict[str, object]:
        return {
            "holder": None if self.holder is None else list(self.holder),
            "refused": dict(self.refused),
            "takeovers": self.takeovers,
            "deadman_events": self.deadman_count,
            "deadman_active": self.deadman_active,
            "rate_limited": self.rate_limited,
            "wob_refused": dict(self.wob_refused),
        }
