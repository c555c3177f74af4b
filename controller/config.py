"""Controller service configuration: TOML sections [law], [safety], [loop], [zenoh], [can],
[mwd], [trace], [clock].

See ``deploy/config/controller.toml`` for a commented example and
:mod:`rigkit.settings` for the precedence (defaults < file < ``--set`` overrides).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

from controller.alarms import AlarmSettings
from controller.clock_sync import ClockSyncSettings
from controller.hmi.settings import HmiSettings
from controller.laws import LAWS, KernelLaw, LawContext
from controller.operator import OperatorSettings
from controller.status import StatusSettings
from rigkit.settings import (
    MAX_ACCELERATION,
    MAX_DURATION_S,
    MAX_SPEED_RAD_S,
    MAX_TAU_S,
    SettingsError,
    from_mapping,
    require,
    require_cpus,
    require_in,
)
from rigkit.telemetry import TraceSettings
from rigkit.transport.can import CanSettings
from rigkit.transport.links import LINKS
from rigkit.transport.zenoh import ZenohSettings
from rigkit.well import Well, WellError, default_well, load_well

LOOP_MODES = ("realtime", "lockstep")
SENSING_MODES = ("mwd", "surface", "fused")
OBSERVER_FACTOR = 1.5  # the observer's zeta and tau may differ from the well's this much


@dataclass(frozen=True)
class LawSettings:
    """The ``[law]`` table: which law (``mode``, any name in :data:`controller.laws.LAWS`),
    what it is asked for, and the delay compensation every law shares.

    Keys this table does not name are the law's own tuning (``k0``, ``k1``, ...): they are
    checked against the law's ``Tuning`` dataclass and kept in ``tuning``.  ``tau`` is the
    string's delay; 0 (the default) derives it from ``well`` (a well TOML; empty: the
    paper's table), so a user's well gets its own tau unless the operator overrides it.
    """

    OPEN_FIELD: ClassVar[str] = "tuning"

    mode: str = "product"
    setpoint: float = 40.0
    tau: float = 0.0
    well: str = ""
    stick_threshold: float = 0.1
    # 100 ms: the centred fit is also the derivative filter that keeps the paper's gains
    # stable when the string's delay differs from tau (docs/controller.md)
    derivative_window_s: float = 0.1
    actuation_lead_s: float = -1.0  # < 0: half a control period (the actuator's hold)
    sensing: str = "mwd"  # mwd | surface | fused: where z(t - tau) comes from
    impedance: float = 0.0  # the observer's zeta [N m s]; 0: sqrt(I G J) of the well
    fusion_time_s: float = 10.0  # fused: time constant of the observer's bias estimate
    fusion_window_s: float = 5.0  # fused: how far the MWD's instant may be off, either side
    fusion_max_bias_rad_s: float = 1.0  # fused: a larger MWD - observer residual is refused
    observer_smoothing_s: float = 0.05  # low-pass of the observed z (tau errors at high f)
    tuning: Any = None

    def __post_init__(self) -> None:
        law = LAWS.get(self.mode)
        require(law is not None, f"law.mode: one of {tuple(sorted(LAWS))}, got {self.mode!r}")
        assert law is not None
        raw = self.tuning if self.tuning is not None else {}
        if not isinstance(raw, law.Tuning):
            if not isinstance(raw, dict):
                raise SettingsError(f"law.tuning: expected a table, got {raw!r}")
            object.__setattr__(self, "tuning", from_mapping(law.Tuning, raw, "law"))
        require_in("law.setpoint", self.setpoint, 0.0, MAX_SPEED_RAD_S)
        require_in("law.tau", self.tau, 0.0, MAX_TAU_S)  # 0: from the well
        require_in("law.stick_threshold", self.stick_threshold, 0.0, 10.0)
        require_in("law.actuation_lead_s", self.actuation_lead_s, -1.0, 1.0)
        require_in("law.impedance", self.impedance, 0.0, 1e7)
        if self.tau == 0.0:
            object.__setattr__(self, "tau", self.load_well().constants().tau)
        require(
            1e-4 <= self.derivative_window_s < self.tau,
            f"law.derivative_window_s: must lie in [1e-4, tau = {self.tau:.4g}) s, "
            f"got {self.derivative_window_s!r}",
        )
        require(
            self.sensing in SENSING_MODES,
            f"law.sensing: one of {SENSING_MODES}, got {self.sensing!r}",
        )
        require_in("law.fusion_time_s", self.fusion_time_s, 0.0, 3600.0, lo_open=True)
        require_in("law.fusion_window_s", self.fusion_window_s, 0.0, 20.0)
        require_in("law.fusion_max_bias_rad_s", self.fusion_max_bias_rad_s, 0.0, 50.0, True)
        require_in("law.observer_smoothing_s", self.observer_smoothing_s, 0.0, 10.0)
        if self.sensing != "mwd":
            self._check_observer()

    def _check_observer(self) -> None:
        """The observer's zeta and tau within ``OBSERVER_FACTOR`` of the well's."""
        c = self.load_well().constants()
        require(math.isfinite(self.impedance) and self.impedance >= 0, "law.impedance: >= 0")
        for key, value, nominal in (
            ("impedance", self.impedance or c.impedance, c.impedance),
            ("tau", self.tau, c.tau),
        ):
            ratio = value / nominal
            require(
                1.0 / OBSERVER_FACTOR <= ratio <= OBSERVER_FACTOR,
                f"law.{key}: {value:.4g} is {ratio:.2f} times the well's {nominal:.4g}; the "
                f"surface observer needs it within a factor {OBSERVER_FACTOR:g}",
            )

    def load_well(self) -> Well:
        """The ``well`` key's well (empty: the paper's table); an error names ``law.well``."""
        try:
            return load_well(self.well) if self.well else default_well()
        except WellError as exc:
            raise SettingsError(f"law.well: {exc}") from None

    def observer_impedance(self, well: Well) -> float:
        return self.impedance or well.constants().impedance

    def context(self, safety: SafetySettings, well: Well | None = None) -> LawContext:
        """What the law knows: ``well`` (default: the ``well`` key's file) and ``tau``."""
        if well is None:
            well = self.load_well()
        return LawContext(
            self.setpoint,
            self.stick_threshold,
            safety.min_speed,
            safety.max_speed,
            well,
            self.tau,
            self.sensing,
        )

    def build(self, safety: SafetySettings, well: Well | None = None) -> KernelLaw:
        """The configured law, ready to run, tuned for ``well`` (default: the ``well`` key)."""
        return LAWS[self.mode](self.tuning, self.context(safety, well))


@dataclass(frozen=True)
class SafetySettings:
    min_speed: float = 0.0
    max_speed: float = 120.0
    max_acceleration: float = 60.0
    fallback_speed: float = -1.0  # < 0: Omega0 (paper) or the integrator's speed (product)
    stale_timeout_s: float = 0.5
    max_extrapolation_s: float = 0.05
    bit_speed_min: float = -10.0
    bit_speed_max: float = 250.0
    future_tolerance_s: float = 0.05
    drive_rating_rad_s: float = 150.0  # the top drive's rated speed: max_speed may not exceed it
    # MWD samples this far from what the surface signals say of a steady bit are suspect
    mwd_plausibility_rad_s: float = 3.0  # 0: no check
    mwd_max_rate_hz: float = 1000.0  # bit-speed samples beyond this rate (1 s burst) refused
    # a sample whose change from the last needs a faster bit acceleration is refused; 0: no
    # check (the paper's bit: friction and string torque over I_B, about 340 rad/s^2)
    mwd_max_bit_acceleration_rad_s2: float = 1000.0

    @classmethod
    def unchecked(cls, **values: float) -> SafetySettings:
        """Settings outside the ranges a config may give: the ideal velocity source of the
        offline studies (no limit any command reaches).  Never built from a config."""
        settings = object.__new__(cls)
        for f in dataclasses.fields(cls):
            object.__setattr__(settings, f.name, values.get(f.name, f.default))
        return settings

    def __post_init__(self) -> None:
        require_in("safety.drive_rating_rad_s", self.drive_rating_rad_s, 0.0, MAX_SPEED_RAD_S, True)
        rating = self.drive_rating_rad_s
        require_in("safety.min_speed", self.min_speed, 0.0, rating)
        require_in("safety.max_speed", self.max_speed, 0.0, rating, lo_open=True)
        require(self.min_speed < self.max_speed, "safety.min_speed: must be below max_speed")
        require_in(
            "safety.max_acceleration", self.max_acceleration, 0.0, MAX_ACCELERATION, lo_open=True
        )
        require_in("safety.fallback_speed", self.fallback_speed, -1.0, rating)
        require_in("safety.stale_timeout_s", self.stale_timeout_s, 0.0, 3600.0, lo_open=True)
        require_in("safety.max_extrapolation_s", self.max_extrapolation_s, 0.0, 10.0)
        require_in("safety.bit_speed_min", self.bit_speed_min, -MAX_SPEED_RAD_S, MAX_SPEED_RAD_S)
        require_in("safety.bit_speed_max", self.bit_speed_max, -MAX_SPEED_RAD_S, MAX_SPEED_RAD_S)
        require_in("safety.future_tolerance_s", self.future_tolerance_s, 0.0, 60.0)
        require_in("safety.mwd_plausibility_rad_s", self.mwd_plausibility_rad_s, 0.0, 100.0)
        require_in("safety.mwd_max_rate_hz", self.mwd_max_rate_hz, 0.01, 100_000.0)
        require_in(
            "safety.mwd_max_bit_acceleration_rad_s2",
            self.mwd_max_bit_acceleration_rad_s2,
            0.0,
            1e6,
        )
        require(
            self.bit_speed_min < self.bit_speed_max,
            "safety.bit_speed_min: must be below bit_speed_max",
        )


@dataclass(frozen=True)
class LoopSettings:
    mode: str = "realtime"
    rate_hz: float = 200.0
    duration_s: float = -1.0  # < 0: run until stopped
    sync_timeout_s: float = 0.2
    fault_stall_after_s: float = -1.0  # fault injection: the loop hangs after this long
    cpu_affinity: list[int] = field(default_factory=list)  # e.g. [1]: a core of its own
    realtime_priority: int = 0  # > 0: SCHED_FIFO at this priority (needs CAP_SYS_NICE)

    def __post_init__(self) -> None:
        require(self.mode in LOOP_MODES, f"loop.mode: one of {LOOP_MODES}, got {self.mode!r}")
        require_in("loop.rate_hz", self.rate_hz, 1.0, 5000.0)
        require_in("loop.duration_s", self.duration_s, -1.0, MAX_DURATION_S)
        require_in("loop.sync_timeout_s", self.sync_timeout_s, 0.0, 60.0, lo_open=True)
        require_in("loop.fault_stall_after_s", self.fault_stall_after_s, -1.0, MAX_DURATION_S)
        require_cpus("loop.cpu_affinity", self.cpu_affinity)
        require(0 <= self.realtime_priority <= 99, "loop.realtime_priority: must lie in [0, 99]")


@dataclass(frozen=True)
class CommandSettings:
    """``[command]``: ``writer_id``, this controller's identity on the command key (the
    top-drive gateway admits one writer at a time, see ``plant_emulator.command_gate``)."""

    writer_id: int = 1

    def __post_init__(self) -> None:
        require(
            isinstance(self.writer_id, int) and 0 < self.writer_id < 1 << 32,
            f"command.writer_id: an integer in [1, 2^32), got {self.writer_id!r}",
        )


@dataclass(frozen=True)
class MwdLinkSettings:
    """``transport``: the MWD link by name (:data:`rigkit.transport.links.LINKS`)."""

    transport: str = "can"

    def __post_init__(self) -> None:
        require(
            self.transport in LINKS,
            f"mwd.transport: one of {tuple(LINKS)}, got {self.transport!r}",
        )


@dataclass(frozen=True)
class ControllerConfig:
    law: LawSettings = field(default_factory=LawSettings)
    safety: SafetySettings = field(default_factory=SafetySettings)
    loop: LoopSettings = field(default_factory=LoopSettings)
    command: CommandSettings = field(default_factory=CommandSettings)
    zenoh: ZenohSettings = field(default_factory=ZenohSettings)
    mwd: MwdLinkSettings = field(default_factory=MwdLinkSettings)
    can: CanSettings = field(default_factory=CanSettings)
    trace: TraceSettings = field(default_factory=TraceSettings)
    clock: ClockSyncSettings = field(default_factory=ClockSyncSettings)
    operator: OperatorSettings = field(default_factory=OperatorSettings)
    status: StatusSettings = field(default_factory=StatusSettings)
    alarms: AlarmSettings = field(default_factory=AlarmSettings)
    hmi: HmiSettings = field(default_factory=HmiSettings)
