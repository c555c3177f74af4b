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


@pytest.mark.lockstep
def test_a_lumped_string_runs_through_the_services(tmp_path):
    """The paper's well as one lumped mode (``[string] model = "lumped"``) in the plant's
    and the controller's processes, lockstep over CAN: the product holds its request."""
    from hil.harness.session import run_hil
    from hil.scenarios.scenario import scenario_from_mapping

    text = (ROOT / "rigkit" / "default_well.toml").read_text()
    (tmp_path / "lumped.toml").write_text(text.replace("[bha]", 'model = "lumped"\n\n[bha]'))
    tables = {
        "scenario": {"omega0": 10.0, "duration_s": 20.0, "well": "lumped.toml"},
        "law": {"mode": "product", "setpoint": 8.0},
        "loop": {"mode": "lockstep"},
    }
    summary = run_hil(scenario_from_mapping(tables, "lumped", tmp_path), "can", tmp_path / "run")
    assert summary["stick_fraction"] == 0.0
    assert summary["bit_speed_mean"] == pytest.approx(8.0, rel=0.01)
