"""Shared fixtures."""

from __future__ import annotations

import pytest

from controller.well import Well, default_well


@pytest.fixture(scope="session")
def well() -> Well:
    return default_well()
