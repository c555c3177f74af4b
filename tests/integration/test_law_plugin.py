"""A new law is one class plus its registration: config, simulate and the virtual HIL loop
then run it with no other file edited.

The trivial law here is proportional feedback on the delayed bit speed,
Omega = z_ref + kp (z_ref - z(t - tau)).  Its sliding equilibrium is solved independently
(brentq on the well's friction law): T(z) = c_a (Omega - z) with Omega = z_ref + kp (z_ref - z).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import pytest
from scipy.optimize import brentq

from controller.config import ControllerConfig
from controller.laws import LAWS, KernelLaw, LawContext, register
from controller.laws.base import S_GUARD, S_U
from hil.cli import main as cli_main
from hil.engines.simulate import EngineOptions, simulate
from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import engagement, scenario_from_mapping
from plant_emulator.friction import sliding_bit_torque
from rigkit.settings import SettingsError, load_settings
from rigkit.well import default_well


@dataclass(frozen=True)
class ProportionalTuning:
    kp: float = 0.5


class ProportionalLaw(KernelLaw):
    name = "test_proportional"
    Tuning = ProportionalTuning

    @staticmethod
    def pack(tuning: ProportionalTuning, context: LawContext) -> Sequence[float]:
        return (tuning.kp, context.setpoint)

    @staticmethod
    def update(p, s, z, zdot, v, torque, dt):
        u = p[0] * (p[1] - z)
        s[S_U] = u
        s[S_GUARD] = 0.0
        return p[1] + u

    @staticmethod
    def engage(p, s, command, z, zdot, v, torque):
        s[S_GUARD] = 0.0


@pytest.fixture
def proportional():
    register(ProportionalLaw)
    yield ProportionalLaw
    LAWS.pop(ProportionalLaw.name)


def _equilibrium(setpoint: float, kp: float) -> float:
    well = default_well()
    c_a = well.top_damping_n_m_s

    def residual(z: float) -> float:
        omega = setpoint + kp * (setpoint - z)
        return float(sliding_bit_torque(well, z)) - c_a * (omega - z)

    return float(brentq(residual, 1e-6, 100.0, xtol=1e-12))


def test_the_service_config_selects_it_and_checks_its_tuning(proportional):
    cfg = load_settings(
        ControllerConfig, None, ["law.mode=test_proportional", "law.test_proportional.kp=0.05"]
    )
    assert isinstance(cfg.law.tuning, ProportionalTuning)
    assert cfg.law.tuning.kp == 0.05
    with pytest.raises(SettingsError, match=r"law\.test_proportional\.ki .*valid: kp"):
        load_settings(
            ControllerConfig, None, ["law.mode=test_proportional", "law.test_proportional.ki=1"]
        )


@pytest.mark.slow
def test_simulate_runs_it_to_the_independent_equilibrium(proportional):
    z_bar = _equilibrium(30.0, 0.05)
    case = engagement(
        40.0, "test_proportional", setpoint=30.0, duration_s=60.0, tuning={"kp": 0.05}
    )
    for engine in ("compiled", "runtime"):
        signals = simulate(case, EngineOptions(engine=engine, every_step=engine == "compiled"))
        assert signals.bit_speed[-1] == pytest.approx(z_bar, abs=2e-3), engine
        # not the setpoint: a proportional law on a viscous coupling leaves an offset
        assert abs(signals.bit_speed[-1] - 30.0) > 0.5


@pytest.mark.slow
def test_the_cli_and_the_virtual_hil_loop_run_it(proportional, tmp_path):
    summary = tmp_path / "s.json"
    code = cli_main(
        [
            "simulate",
            "--controller",
            "test_proportional",
            "--omega0",
            "40",
            "--setpoint",
            "30",
            "--tune",
            "kp=0.05",
            "--duration",
            "60",
            "--summary",
            str(summary),
        ]
    )
    assert code == 0
    import json

    # the mean over the last half (30-60 s) of a loop still settling: within 0.02 rad/s
    assert json.loads(summary.read_text())["bit_speed_mean"] == pytest.approx(
        _equilibrium(30.0, 0.05), abs=0.02
    )
    scenario = scenario_from_mapping(
        {
            "scenario": {"omega0": 40.0, "duration_s": 60.0},
            "law": {
                "mode": "test_proportional",
                "setpoint": 30.0,
                "test_proportional": {"kp": 0.05},
            },
        },
        "plugin",
    )
    run = run_virtual(scenario, "zenoh")
    assert run.summary["bit_speed_mean"] == pytest.approx(_equilibrium(30.0, 0.05), abs=0.02)
    assert run.records["bit_speed"][-1] == pytest.approx(_equilibrium(30.0, 0.05), abs=2e-3)
    assert run.controller.core.source_counts["feedback"] > 0.9 * run.controller.ticks


def test_an_unregistered_law_is_refused_with_the_registered_names():
    with pytest.raises(SettingsError, match=r"law\.mode: one of .*'paper', 'paper_pi', 'product'"):
        load_settings(ControllerConfig, None, ["law.mode=test_proportional"])
    with pytest.raises(SystemExit) as exit_info:
        cli_main(["simulate", "--controller", "test_proportional", "--omega0", "10"])
    assert exit_info.value.code == 2
