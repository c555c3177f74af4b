"""``stickslip demo --well FILE`` runs every part of the demo on that well."""

from __future__ import annotations

import json
import math
import subprocess
import tomllib
from pathlib import Path

import pytest

from hil.harness.session import entry_point

pytestmark = [pytest.mark.process]

ROOT = Path(__file__).resolve().parents[2]


def test_demo_runs_on_the_given_well_and_names_it(tmp_path):
    text = (ROOT / "rigkit" / "default_well.toml").read_text()
    well = tmp_path / "long.toml"
    well.write_text(text.replace("length_m = 1172.0", "length_m = 1289.2"))  # 10 % longer
    out = tmp_path / "demo"
    done = subprocess.run(
        [*entry_point("stickslip"), "demo", "--well", str(well), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    # tau = L sqrt(I / (G J)), from the file's own values
    s = tomllib.loads(well.read_text())["string"]
    tau = s["length_m"] * math.sqrt(
        s["inertia_per_length_kg_m"] / (s["shear_modulus_pa"] * s["polar_moment_m4"])
    )
    assert summary["well"] == {"path": str(well), "tau": pytest.approx(tau, rel=1e-12)}
    for service, section in (("plant", "scenario"), ("controller", "law")):
        config = tomllib.loads((out / f"{service}.toml").read_text())
        assert config[section]["well"] == str(well)
    assert summary["stick_slip"] is False
