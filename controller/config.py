"""Controller service configuration: TOML sections [law], [safety], [loop], [zenoh], [mwd], [trace].

See ``deploy/config/controller.toml`` for a commented example and
:mod:`controller.settings` for the precedence (defaults < file < ``--set`` overrides).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from controller.law import PAPER_K0, PAPER_K1
from controller.settings import require

LAW_MODES = ("paper", "product")
LOOP_MODES = ("realtime", "lockstep")
MWD_TRANSPORTS = ("can", "zenoh")


@dataclass(frozen=True)
class LawSettings:
    """``paper``: (26) literally, setpoint = Omega0.  ``product``: (26) about the requested
    bit speed (setpoint) plus integral action and the stall guard."""

    mode: str = "product"
    k0: float = PAPER_K0
    k1: float = PAPER_K1
    setpoint: float = 40.0
    tau: float = 0.3718598929810013
    integral_gain: float = 0.3
    stall_guard_speed: float = 6.7
    stick_threshold: float = 0.1
    # 100 ms: the centred fit is also the derivative filter that keeps the paper's gains
    # stable when the string's delay differs from tau (README, "Does the loop really work?")
    derivative_window_s: float = 0.1
    actuation_lead_s: float = -1.0  # < 0: half a control period (the actuator's hold)

    def __post_init__(self) -> None:
        require(self.mode in LAW_MODES, f"law.mode: one of {LAW_MODES}, got {self.mode!r}")
        require(self.tau > 0, f"law.tau: must be > 0, got {self.tau}")
        require(self.integral_gain >= 0, "law.integral_gain: must be >= 0")
        require(self.stall_guard_speed >= 0, "law.stall_guard_speed: must be >= 0")
        require(self.stick_threshold >= 0, "law.stick_threshold: must be >= 0")
        require(
            0 < self.derivative_window_s < self.tau, "law.derivative_window_s: must lie in (0, tau)"
        )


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

    def __post_init__(self) -> None:
        require(self.min_speed < self.max_speed, "safety.min_speed: must be below max_speed")
        require(self.max_acceleration > 0, "safety.max_acceleration: must be > 0")
        require(self.stale_timeout_s > 0, "safety.stale_timeout_s: must be > 0")
        require(self.max_extrapolation_s >= 0, "safety.max_extrapolation_s: must be >= 0")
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
        require(1.0 <= self.rate_hz <= 5000.0, "loop.rate_hz: must lie in [1, 5000]")
        require(self.sync_timeout_s > 0, "loop.sync_timeout_s: must be > 0")
        require(0 <= self.realtime_priority <= 99, "loop.realtime_priority: must lie in [0, 99]")


@dataclass(frozen=True)
class ZenohSettings:
    """Explicit endpoints, no scouting.  Non-loopback endpoints need ``allow_remote``
    (a rig whose Zenoh router is on the rig network); defaults and tests stay on loopback."""

    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    mode: str = "peer"
    allow_remote: bool = False


@dataclass(frozen=True)
class MwdLinkSettings:
    transport: str = "can"
    can_interface: str = "remote"
    can_channel: str = "ws://127.0.0.1:54701/"

    def __post_init__(self) -> None:
        require(
            self.transport in MWD_TRANSPORTS,
            f"mwd.transport: one of {MWD_TRANSPORTS}, got {self.transport!r}",
        )


@dataclass(frozen=True)
class TraceSettings:
    rrd_path: str = "controller.rrd"
    recording_id: str = "stickslip"
    stats_path: str = ""
    flush_rows: int = 2000
    # a footer indexes every chunk and the sink holds that index in memory until it closes
    write_footer: bool = False
    rotate_minutes: float = 0.0  # > 0: a new file this often ({start} names each one)
    keep_files: int = 0  # > 0: the newest files of rrd_path's pattern kept, older deleted
    epoch_ns: int = -1  # < 0: the process start; the harness sets one for every process

    def __post_init__(self) -> None:
        require(self.flush_rows >= 1, "trace.flush_rows: must be >= 1")
        require(
            self.rotate_minutes == 0.0 or self.rotate_minutes >= 1.0,
            f"trace.rotate_minutes: 0 (never) or >= 1, got {self.rotate_minutes!r}",
        )
        require(self.keep_files >= 0, "trace.keep_files: must be >= 0 (0 keeps every file)")
        if self.rotate_minutes or self.keep_files:
            require(
                "{start}" in self.rrd_path,
                "trace.rrd_path: must contain {start} when trace.rotate_minutes or "
                f"trace.keep_files is set, got {self.rrd_path!r}",
            )


@dataclass(frozen=True)
class ControllerConfig:
    law: LawSettings = field(default_factory=LawSettings)
    safety: SafetySettings = field(default_factory=SafetySettings)
    loop: LoopSettings = field(default_factory=LoopSettings)
    zenoh: ZenohSettings = field(default_factory=ZenohSettings)
    mwd: MwdLinkSettings = field(default_factory=MwdLinkSettings)
    trace: TraceSettings = field(default_factory=TraceSettings)
