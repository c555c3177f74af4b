"""The ``[law]`` table: which law, what it is asked for, what it knows of the well, and the
delay compensation and sensing every law shares; each law's own tuning in its own table.

A law's tuning lives in the table named after it, ``[law.product]``, ``[law.paper]``, ...
(its ``Tuning`` dataclass declares the keys); ``law.mode`` picks the law that runs, and
the tables of the other laws are checked too, so that a driller's switch to another law
(``operator.laws``) runs it on its configured tuning.  A tuning key written straight
into ``[law]`` is refused with the table it belongs in.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from controller.laws.base import LAWS, KernelLaw, LawContext
from rigkit.settings import (
    MAX_SPEED_RAD_S,
    MAX_TAU_S,
    Settings,
    SettingsError,
    require,
    setting,
    tables_from,
)
from rigkit.well import Well, WellError, default_well, load_well

if TYPE_CHECKING:
    from controller.safety import SafetySettings

SENSING_MODES = ("mwd", "surface", "fused")
OBSERVER_FACTOR = 1.5  # the observer's zeta and tau may differ from the well's this much


def _law_names() -> tuple[str, ...]:
    return tuple(sorted(LAWS))


@dataclass(frozen=True)
class LawSettings(Settings):
    """The ``[law]`` table: which law (``mode``), what it is asked for, the well it is tuned
    on, and the delay compensation and sensing every law shares; ``[law.NAME]`` tables hold
    each law's own tuning."""

    SECTION = "law"
    TABLES: ClassVar[str] = "tunings"

    mode: str = setting("product", choices=_law_names, help="the law that runs (docs/laws.md)")
    setpoint: float = setting(
        40.0, unit="rad/s", ge=0.0, le=MAX_SPEED_RAD_S, help="the requested bit speed"
    )
    tau: float = setting(
        0.0, unit="s", ge=0.0, le=MAX_TAU_S, help="the string's delay; 0: the well's own"
    )
    well: str = setting("", help="the well the law is tuned on (TOML); empty: the paper's table")
    stick_threshold: float = setting(
        0.1, unit="rad/s", ge=0.0, le=10.0, help="a bit at or below this speed is stuck"
    )
    # 100 ms: the centred fit is also the derivative filter that keeps the paper's gains
    # stable when the string's delay differs from tau (docs/controller.md)
    derivative_window_s: float = setting(
        0.0,
        unit="s",
        ge=0.0,
        le=10.0,
        help="the centred fit for z'(t - tau), below tau; 0: min(0.1 s, tau / 2)",
    )
    actuation_lead_s: float = setting(
        -1.0, unit="s", ge=-1.0, le=1.0, help="< 0: half a control period (the actuator's hold)"
    )
    sensing: str = setting(
        "mwd", choices=SENSING_MODES, help="where z(t - tau) comes from: mwd, surface or fused"
    )
    impedance: float = setting(
        0.0, unit="N m s", ge=0.0, le=1e7, help="the observer's zeta; 0: sqrt(I G J) of the well"
    )
    fusion_time_s: float = setting(
        10.0, unit="s", gt=0.0, le=3600.0, help="fused: the observer's bias estimate's time"
    )
    fusion_window_s: float = setting(
        5.0, unit="s", ge=0.0, le=20.0, help="fused: how far the MWD's instant may be off"
    )
    fusion_max_bias_rad_s: float = setting(
        1.0, unit="rad/s", gt=0.0, le=50.0, help="fused: a larger MWD - observer residual: refused"
    )
    observer_smoothing_s: float = setting(
        0.05, unit="s", ge=0.0, le=10.0, help="low-pass of the observed z (tau errors at high f)"
    )
    drive_torque_limit_n_m: float = setting(
        0.0,
        unit="N m",
        ge=0.0,
        le=1e7,
        help="the top drive's motor torque limit, as the rig engineer knows it; 0: unknown",
    )
    drive_bandwidth_rad_s: float = setting(
        0.0,
        unit="rad/s",
        ge=0.0,
        le=200.0,
        help="the top drive's own speed-loop bandwidth, as known; 0: unknown",
    )
    tunings: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def table_classes(cls) -> dict[str, type]:
        """The sub-tables ``[law.NAME]``: each registered law's tuning."""
        return {name: law.Tuning for name, law in sorted(LAWS.items())}

    @classmethod
    def unknown_key_hint(cls, key: str) -> str | None:
        owners = [
            name
            for name, law in sorted(LAWS.items())
            if key in {f.name for f in dataclasses.fields(law.Tuning)}
        ]
        if owners:
            return (
                f"law.{key}: a key of the tuning of {', '.join(owners)}: write it in its own "
                f"table, [law.{owners[0]}] {key} = ..."
            )
        return None

    def validate(self) -> None:
        fields = [f.name for f in dataclasses.fields(self) if f.name != self.TABLES]
        tunings = tables_from(self.tunings, self.table_classes(), "law.", fields)
        object.__setattr__(self, "tunings", tunings)
        if self.tau == 0.0:
            object.__setattr__(self, "tau", self.load_well().constants().tau)
        if self.derivative_window_s == 0.0:
            object.__setattr__(self, "derivative_window_s", min(0.1, 0.5 * self.tau))
        require(
            1e-4 <= self.derivative_window_s < self.tau,
            f"law.derivative_window_s: must lie in [1e-4, tau = {self.tau:.4g}) s, "
            f"got {self.derivative_window_s!r}",
        )

    @property
    def tuning(self) -> Any:
        """The running law's tuning: its table, or its defaults."""
        return self.tuning_of(self.mode)

    def tuning_of(self, name: str) -> Any:
        return self.tunings.get(name) or LAWS[name].Tuning()

    def check_observer(self, well: Well) -> None:
        """The observer's zeta and tau within ``OBSERVER_FACTOR`` of those of ``well``, the
        well the law is told (an observer on surface signals only)."""
        if self.sensing == "mwd":
            return
        c = well.constants()
        for key, value, nominal in (
            ("impedance", self.impedance or c.impedance, c.impedance),
            ("tau", self.tau, c.tau),
        ):
            ratio = value / nominal
            require(
                math.isfinite(ratio) and 1.0 / OBSERVER_FACTOR <= ratio <= OBSERVER_FACTOR,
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
        self.check_observer(well)
        return LawContext(
            self.setpoint,
            self.stick_threshold,
            safety.min_speed,
            safety.max_speed,
            well,
            self.tau,
            self.sensing,
            self.drive_torque_limit_n_m,
            self.drive_bandwidth_rad_s,
        )

    def build(self, safety: SafetySettings, well: Well | None = None) -> KernelLaw:
        """The configured law, ready to run, tuned for ``well`` (default: the ``well`` key)."""
        return LAWS[self.mode](self.tuning, self.context(safety, well))
