"""The error every settings check raises: its message names the key."""

from __future__ import annotations


class SettingsError(ValueError):
    """Bad configuration; the message names the key."""
