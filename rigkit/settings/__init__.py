"""Settings: declared once (:mod:`.declare`), loaded from TOML with overrides
(:mod:`.loader`), described for people and editors (:mod:`.describe`)."""

from rigkit.settings.declare import Settings, Spec, setting, spec_of
from rigkit.settings.errors import SettingsError
from rigkit.settings.limits import (
    MAX_ACCELERATION,
    MAX_CPU,
    MAX_DURATION_S,
    MAX_SEED,
    MAX_SPEED_RAD_S,
    MAX_TAU_S,
)
from rigkit.settings.loader import (
    from_mapping,
    load_settings,
    parse_override,
    require,
    tables_from,
    unwritable,
)

__all__ = [
    "MAX_ACCELERATION",
    "MAX_CPU",
    "MAX_DURATION_S",
    "MAX_SEED",
    "MAX_SPEED_RAD_S",
    "MAX_TAU_S",
    "Settings",
    "SettingsError",
    "Spec",
    "from_mapping",
    "load_settings",
    "parse_override",
    "require",
    "setting",
    "spec_of",
    "tables_from",
    "unwritable",
]
