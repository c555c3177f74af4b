"""Plant-emulator service configuration (TOML sections, see ``deploy/config/plant.toml``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from plant_emulator.actuator import ActuatorSettings
from plant_emulator.command_gate import GatewaySettings
from plant_emulator.mwd import MwdSettings
from plant_emulator.top_drive import TopDriveSettings
from rigkit.settings import (
    MAX_DURATION_S,
    MAX_SPEED_RAD_S,
    SEED_RANGE,
    require,
    require_cpus,
    require_in,
    require_int_in,
)
from rigkit.telemetry import TraceSettings
from rigkit.transport.can import CanSettings
from rigkit.transport.faults import FaultSettings
from rigkit.transport.zenoh import ZenohSettings


@dataclass(frozen=True)
class RunSettings:
    """The ``[scenario]`` table: the run the plant plays (its name is the scenario files')."""

    omega0: float = 40.0  # top-drive speed when the bit engages, rad/s
    duration_s: float = 60.0  # lockstep: the run's length; realtime: < 0 runs until stopped
    disturbance: float = 0.0  # bound W on |omega| of (3)
    seed: int = 0
    well: str = ""  # well TOML; empty: the paper's table

    def __post_init__(self) -> None:
        require_in("scenario.omega0", self.omega0, 0.0, MAX_SPEED_RAD_S)
        require_in("scenario.duration_s", self.duration_s, -1.0, MAX_DURATION_S)
        require_in("scenario.disturbance", self.disturbance, 0.0, 1000.0)
        require_int_in("scenario.seed", self.seed, *SEED_RANGE)


@dataclass(frozen=True)
class SurfaceSensorSettings:
    """The ``[surface]`` table: the rig's surface sensors as they err (a speed offset, a
    torque gain), what the controller's surface observer has to live with."""

    speed_bias_rad_s: float = 0.0
    torque_gain: float = 1.0

    def __post_init__(self) -> None:
        require_in("surface.speed_bias_rad_s", self.speed_bias_rad_s, -5.0, 5.0)
        require_in("surface.torque_gain", self.torque_gain, 0.5, 2.0)


@dataclass(frozen=True)
class PlantLoopSettings:
    mode: str = "realtime"
    control_rate_hz: float = 200.0  # lockstep: one tick per control period
    surface_rate_hz: float = 100.0
    max_step_s: float = 1e-3
    command_timeout_s: float = 2.0
    tick_retry_s: float = 0.2
    cpu_affinity: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        require(self.mode in ("realtime", "lockstep"), "loop.mode: 'realtime' or 'lockstep'")
        require(1 <= self.control_rate_hz <= 5000, "loop.control_rate_hz: must lie in [1, 5000]")
        require_in("loop.surface_rate_hz", self.surface_rate_hz, 0.1, 1000.0)
        require_in("loop.max_step_s", self.max_step_s, 1e-5, 0.01)
        require_in("loop.command_timeout_s", self.command_timeout_s, 0.0, 60.0, lo_open=True)
        require_in("loop.tick_retry_s", self.tick_retry_s, 0.0, 60.0, lo_open=True)
        require_cpus("loop.cpu_affinity", self.cpu_affinity)


def _plant_zenoh() -> ZenohSettings:
    """The plant listens where the controller's default connects."""
    return ZenohSettings(listen=["tcp/127.0.0.1:7447"], connect=[])


@dataclass(frozen=True)
class PlantTraceSettings(TraceSettings):
    """The controller's trace settings, plus the .npz of the true signals."""

    PATH_FIELDS: ClassVar[tuple[str, ...]] = (
        "rrd_path",
        "stats_path",
        "trace_path",
        "mwd_log_path",
    )
    rrd_path: str = "plant.rrd"
    trace_path: str = ""  # .npz of the true signals, for the harness's metrics
    mwd_log_path: str = ""  # memory-mode MWD: the tool's log, CSV, written at the end

    def output_paths(self) -> dict[str, str]:
        return {
            **super().output_paths(),
            "trace.trace_path": self.trace_path,
            "trace.mwd_log_path": self.mwd_log_path,
        }


@dataclass(frozen=True)
class PlantConfig:
    scenario: RunSettings = field(default_factory=RunSettings)
    actuator: ActuatorSettings = field(default_factory=ActuatorSettings)
    top_drive: TopDriveSettings = field(default_factory=TopDriveSettings)
    gateway: GatewaySettings = field(default_factory=GatewaySettings)
    surface: SurfaceSensorSettings = field(default_factory=SurfaceSensorSettings)
    mwd: MwdSettings = field(default_factory=MwdSettings)
    faults: FaultSettings = field(default_factory=FaultSettings)
    can: CanSettings = field(default_factory=CanSettings)
    loop: PlantLoopSettings = field(default_factory=PlantLoopSettings)
    zenoh: ZenohSettings = field(default_factory=_plant_zenoh)
    trace: PlantTraceSettings = field(default_factory=PlantTraceSettings)
