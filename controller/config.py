"""The controller service's configuration, assembled from the tables their owners declare:
``[law]`` (:mod:`controller.laws.settings`), ``[safety]`` (:mod:`controller.safety`),
``[loop]`` and ``[command]`` (:mod:`controller.service_settings`), ``[zenoh]``, ``[mwd]``
and each MWD link's own table such as ``[can]`` (:mod:`rigkit.transport`), ``[trace]``
(:mod:`rigkit.telemetry`), ``[clock]``, ``[operator]``, ``[status]``, ``[alarms]`` and
``[hmi]`` and ``[wob]`` (:mod:`controller.wob`).

See ``deploy/config/controller.toml`` for a commented example and :mod:`rigkit.settings`
for the precedence (defaults < file < ``--set`` overrides).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from controller.alarms import AlarmSettings
from controller.clock_sync import ClockSyncSettings
from controller.hmi.settings import HmiSettings
from controller.laws.settings import LawSettings
from controller.operator import OperatorSettings
from controller.safety import SafetySettings
from controller.service_settings import CommandSettings, LoopSettings
from controller.status import StatusSettings
from controller.wob import WobSettings
from rigkit.settings import Settings
from rigkit.telemetry import TraceSettings
from rigkit.transport.links import LinkTables, MwdLinkSettings
from rigkit.transport.zenoh import ZenohSettings


@dataclass(frozen=True)
class ControllerConfig(LinkTables, Settings):
    law: LawSettings = field(default_factory=LawSettings)
    safety: SafetySettings = field(default_factory=SafetySettings)
    loop: LoopSettings = field(default_factory=LoopSettings)
    command: CommandSettings = field(default_factory=CommandSettings)
    zenoh: ZenohSettings = field(default_factory=ZenohSettings)
    mwd: MwdLinkSettings = field(default_factory=MwdLinkSettings)
    trace: TraceSettings = field(default_factory=TraceSettings)
    clock: ClockSyncSettings = field(default_factory=ClockSyncSettings)
    operator: OperatorSettings = field(default_factory=OperatorSettings)
    status: StatusSettings = field(default_factory=StatusSettings)
    alarms: AlarmSettings = field(default_factory=AlarmSettings)
    hmi: HmiSettings = field(default_factory=HmiSettings)
    wob: WobSettings = field(default_factory=WobSettings)
    links: dict[str, Any] = field(default_factory=dict)  # [can], ...: rigkit.transport.links

    def validate(self) -> None:
        self.check_link_tables([f.name for f in dataclasses.fields(self) if f.name != "links"])
