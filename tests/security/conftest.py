"""Attacks on the real services: each run gets its own directory, ports and namespaces."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(autouse=True)
def _no_rerun_analytics(monkeypatch):
    monkeypatch.setenv("RERUN_ANALYTICS", "0")
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    yield


def pytest_collection_modifyitems(items):
    for item in items:
        if os.sep + "security" + os.sep in str(item.fspath):
            item.add_marker(pytest.mark.security)
