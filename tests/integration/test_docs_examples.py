"""The example in docs/api.md runs as it stands and says what the product does: the open
loop stick-slips at 10 rad/s (about half the time stuck), the product holds 8 rad/s on
the paper's well and on one 20 % longer."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"


@pytest.mark.slow
def test_the_api_example_runs_and_holds_the_request():
    code = (DOCS / "api.md").read_text().split("```python\n", 1)[1].split("```", 1)[0]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(code, {})
    lines = out.getvalue().splitlines()
    found = {
        (m["well"].strip(), m["law"]): (float(m["stuck"]), float(m["bit"]))
        for line in lines
        if (m := re.match(r"(?P<well>.+?)\s+(?P<law>\w+): stuck\s+(?P<stuck>[\d.]+)% .* bit "
                          r"(?P<bit>[\d.]+) rad/s", line))
    }  # fmt: skip
    assert len(found) == 4
    for well in ("paper's well", "20 % longer"):
        assert 30.0 < found[(well, "none")][0] < 70.0
        assert found[(well, "product")][0] == 0.0
        assert abs(found[(well, "product")][1] - 8.0) < 0.08
    assert lines[-1].startswith("fused mud_pulse 4.9")
