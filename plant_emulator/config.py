"""Plant-emulator service configuration (TOML sections, see ``deploy/config/plant.toml``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

from plant_emulator.actuator import ActuatorSettings
from plant_emulator.command_gate import GatewaySettings
from plant_emulator.drawworks import DrawworksSettings
from plant_emulator.formation import FormationChange
from plant_emulator.mwd import MwdSettings
from plant_emulator.top_drive import TopDriveSettings
from rigkit.settings import (
    MAX_CPU,
    MAX_DURATION_S,
    MAX_SEED,
    MAX_SPEED_RAD_S,
    Settings,
    Spec,
    require,
    setting,
)
from rigkit.telemetry import TraceSettings
from rigkit.transport.faults import FaultSettings
from rigkit.transport.links import LinkTables
from rigkit.transport.zenoh import ZenohSettings

LEASE_PERIODS = 3  # the gateway's lease outlasts this many control periods


@dataclass(frozen=True)
class RunSettings(Settings):
    """The ``[scenario]`` table: the run the plant plays (its name is the scenario files')."""

    SECTION = "scenario"

    omega0: float = setting(
        40.0, unit="rad/s", ge=0.0, le=MAX_SPEED_RAD_S, help="top-drive speed when the bit engages"
    )
    duration_s: float = setting(
        60.0,
        unit="s",
        ge=-1.0,
        le=MAX_DURATION_S,
        help="lockstep: the run's length; realtime: < 0 runs until stopped",
    )
    disturbance: float = setting(
        0.0, unit="rad/s^2", ge=0.0, le=1000.0, help="bound W on |omega| of (3)"
    )
    seed: int = setting(0, ge=0, le=MAX_SEED, help="seed of the disturbance")
    well: str = setting("", help="the plant's well TOML; empty: the paper's table")


@dataclass(frozen=True)
class SurfaceSensorSettings(Settings):
    """The ``[surface]`` table: the rig's surface sensors as they err (a speed offset, a
    torque gain, white noise on both), what the controller's surface observer has to live
    with."""

    SECTION = "surface"

    speed_bias_rad_s: float = setting(
        0.0, unit="rad/s", ge=-5.0, le=5.0, help="offset of the string-top speed sensor"
    )
    torque_gain: float = setting(1.0, ge=0.5, le=2.0, help="gain of the surface torque sensor")
    speed_noise_rad_s: float = setting(
        0.0, unit="rad/s", ge=0.0, le=10.0, help="white noise on the speed sensor (1 sigma)"
    )
    torque_noise_n_m: float = setting(
        0.0, unit="N m", ge=0.0, le=1e5, help="white noise on the torque sensor (1 sigma)"
    )
    seed: int = setting(0, ge=0, le=MAX_SEED, help="seed of the sensors' noise")


@dataclass(frozen=True)
class PlantLoopSettings(Settings):
    SECTION = "loop"

    mode: str = setting(
        "realtime",
        choices=("realtime", "lockstep"),
        help="realtime: the wall clock; lockstep: one tick per control period",
    )
    control_rate_hz: float = setting(
        200.0, unit="Hz", ge=1.0, le=5000.0, help="lockstep: one tick per control period"
    )
    surface_rate_hz: float = setting(
        100.0, unit="Hz", ge=0.1, le=1000.0, help="surface speed and torque samples"
    )
    max_step_s: float = setting(1e-3, unit="s", ge=1e-5, le=0.01, help="largest plant step")
    command_timeout_s: float = setting(
        2.0, unit="s", gt=0.0, le=60.0, help="lockstep: how long a tick waits for its command"
    )
    tick_retry_s: float = setting(
        0.2, unit="s", gt=0.0, le=60.0, help="lockstep: the tick is sent again this often"
    )
    cpu_affinity: list[int] = setting(
        help="e.g. [1]: a core of its own", items=Spec(ge=0, le=MAX_CPU), factory=list
    )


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
    rrd_path: str = setting("plant.rrd", help="the Rerun file (relative: the state folder)")
    trace_path: str = setting("", help=".npz of the true signals, for the harness's metrics")
    mwd_log_path: str = setting("", help="memory-mode MWD: the tool's log, CSV, at the end")

    def output_paths(self) -> dict[str, str]:
        return {
            **super().output_paths(),
            "trace.trace_path": self.trace_path,
            "trace.mwd_log_path": self.mwd_log_path,
        }


@dataclass(frozen=True)
class PlantConfig(LinkTables, Settings):
    scenario: RunSettings = field(default_factory=RunSettings)
    actuator: ActuatorSettings = field(default_factory=ActuatorSettings)
    top_drive: TopDriveSettings = field(default_factory=TopDriveSettings)
    gateway: GatewaySettings = field(default_factory=GatewaySettings)
    drawworks: DrawworksSettings = field(default_factory=DrawworksSettings)
    surface: SurfaceSensorSettings = field(default_factory=SurfaceSensorSettings)
    mwd: MwdSettings = field(default_factory=MwdSettings)
    faults: FaultSettings = field(default_factory=FaultSettings)
    loop: PlantLoopSettings = field(default_factory=PlantLoopSettings)
    zenoh: ZenohSettings = field(default_factory=_plant_zenoh)
    trace: PlantTraceSettings = field(default_factory=PlantTraceSettings)
    formation: list[FormationChange] = setting(
        help="changes of the rock under the bit ([[formation]] tables of a scenario)", factory=list
    )
    links: dict[str, Any] = field(default_factory=dict)  # [can], ...: rigkit.transport.links

    def validate(self) -> None:
        self.check_link_tables([f.name for f in dataclasses.fields(self) if f.name != "links"])
        periods = LEASE_PERIODS / self.loop.control_rate_hz
        require(
            self.gateway.lease_s >= periods,
            f"gateway.lease_s: must be at least {LEASE_PERIODS} control periods "
            f"({periods:g} s at loop.control_rate_hz = {self.loop.control_rate_hz:g}), "
            f"got {self.gateway.lease_s:g}",
        )
