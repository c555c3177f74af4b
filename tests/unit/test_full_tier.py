"""The full tier (``tests/full_tier.py``) ends its log with what failed, session by session."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

FULL_TIER = Path(__file__).resolve().parents[1] / "full_tier.py"


@pytest.mark.process
def test_the_last_lines_name_the_failed_test_and_the_exit_status_is_the_failure(tmp_path):
    (tmp_path / "test_one_fails.py").write_text(
        "def test_holds():\n    assert True\n\n\ndef test_breaks():\n    assert 1 == 2\n"
    )
    done = subprocess.run(
        [sys.executable, str(FULL_TIER), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert done.returncode == 1
    tail = done.stdout.splitlines()[-3:]
    assert tail[0].startswith("[in-process] FAILED ")
    assert "test_breaks" in tail[0]
    assert tail[1].startswith("[in-process] ") and "1 failed, 1 passed" in tail[1]
    assert tail[2] == "full tier: services exit 5, in-process exit 1"
