"""Both services in one process, virtual time, real wire encoding: the product loop."""

from __future__ import annotations

import numpy as np
import pytest

from hil.engines.simulate import EngineOptions, simulate
from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import engagement, scenario_from_mapping
from rigkit.wire import CAN_ID_BIT_SPEED, CanFrame


def _scenario(**sections):
    base = {
        "scenario": {"omega0": 10.0, "duration_s": 30.0},
        "law": {"mode": "product", "setpoint": 8.0},
        "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.05},
        "loop": {"rate_hz": 100.0},
    }
    for k, v in sections.items():
        base.setdefault(k, {}).update(v)
    return scenario_from_mapping(base, "test")


def test_product_controller_removes_stick_slip_and_tracks_the_request(library_run):
    run = library_run("demo")
    assert run.summary["stick_slip"] is False
    assert run.summary["bit_speed_mean"] == pytest.approx(8.0, rel=0.01)
    assert run.summary["bit_speed_max"] - run.summary["bit_speed_min"] < 0.2
    open_loop = simulate(engagement(10.0, duration_s=60.0, well=run.plant.well))
    assert open_loop.stuck[len(open_loop.t) // 2 :].mean() > 0.3
    assert run.controller.malformed == 0


@pytest.mark.parametrize("request_speed", [5.0, 15.0, 30.0])
def test_no_stall_at_any_requested_speed(request_speed):
    run = run_virtual(_scenario(law={"setpoint": request_speed}), "zenoh")
    tail = run.records["bit_speed"][run.records["t"] > 20.0]
    assert tail.min() > 0.5 * request_speed
    assert np.mean(tail) == pytest.approx(request_speed, rel=0.02)


def test_paper_mode_stalls_the_bit_at_10_rad_s():
    run = run_virtual(_scenario(law={"mode": "paper", "setpoint": 10.0}), "can")
    assert run.summary["stick_fraction"] > 0.99


def test_virtual_loop_matches_in_process_simulation():
    sc = _scenario(
        scenario={"omega0": 40.0, "duration_s": 20.0},
        law={"mode": "paper", "setpoint": 40.0},
        safety={"max_acceleration": 5000.0},
        actuator={"max_acceleration": 5000.0},
        mwd={"latency_s": 0.02},
    )
    run = run_virtual(sc, "can")
    ref = simulate(
        engagement(40.0, "paper", duration_s=20.0, well=run.plant.well),
        EngineOptions(every_step=True, ideal_actuator=True),
    )
    z_ref = np.interp(run.records["t"], ref.t, ref.bit_speed)
    rms = np.sqrt(np.mean((run.records["bit_speed"] - z_ref) ** 2))
    assert rms < 0.01 * np.ptp(z_ref)


def test_latency_beyond_tau_falls_back_and_says_so():
    run = run_virtual(_scenario(mwd={"latency_s": 0.6}), "can")
    sources = run.controller.core.source_counts
    assert sources["feedback"] == 0 and sources["extrapolated"] == 0
    assert run.controller.core.accepted > 0
    # holding the operator's top-drive speed (8 rad/s) the open loop stick-slips, but the
    # controller never fed stale values to the law
    assert run.summary["stick_fraction"] > 0.0


def test_dropouts_bursts_jitter_and_noise_keep_the_loop_working():
    run = run_virtual(
        _scenario(
            mwd={
                "dropout": 0.3,
                "burst_probability": 0.01,
                "burst_length": 20,
                "jitter_s": 0.01,
                "noise_rad_s": 0.05,
                "latency_s": 0.2,
            }
        ),
        "can",
    )
    assert run.plant.mwd.lost > 0.25 * run.plant.mwd.sampled
    assert run.summary["stick_slip"] is False
    assert run.summary["bit_speed_mean"] == pytest.approx(8.0, rel=0.03)


def test_garbage_on_the_bus_is_counted_not_fatal():
    rng = np.random.default_rng(0)

    def tamper(t_ns, channel):
        channel.send(CanFrame(0x555, bytes(8)))  # unknown id
        channel.send(CanFrame(CAN_ID_BIT_SPEED, bytes(rng.integers(0, 256, 3, dtype=np.uint8))))

    run = run_virtual(_scenario(), "can", tamper=tamper)
    ticks = run.controller.ticks
    assert run.controller.malformed == 2 * ticks
    assert run.summary["stick_slip"] is False


def _longer_well(tmp_path, factor):
    from importlib import resources

    text = resources.files("rigkit").joinpath("default_well.toml").read_text()
    path = tmp_path / "well.toml"
    path.write_text(text.replace("length_m = 1172.0", f"length_m = {1172.0 * factor}"))
    return str(path)


PAPER_TAU = 0.3718598929810013


def test_the_law_takes_tau_from_the_scenarios_well_unless_set(tmp_path):
    well = _longer_well(tmp_path, 1.05)
    derived = _scenario(scenario={"well": well}).controller
    assert derived.law.tau == pytest.approx(1.05 * PAPER_TAU, rel=1e-9)
    pinned = _scenario(scenario={"well": well}, law={"tau": PAPER_TAU}).controller
    assert pinned.law.tau == PAPER_TAU


@pytest.mark.slow
def test_a_wide_derivative_window_keeps_the_loop_stable_when_tau_is_wrong(tmp_path):
    """The string 5 % longer than the controller's tau: |d| + |b K0| > 1 with the paper's
    gains (``paper_pi``: (26) on a stiff top; ``product`` matches the top's impedance and has
    no neutral term left to destabilise), so a narrow (40 ms) fit lets a neutral root chain
    grow; the default 100 ms centred fit filters it out."""
    well = _longer_well(tmp_path, 1.05)

    def swing(window):
        run = run_virtual(
            _scenario(
                scenario={"well": well, "duration_s": 90.0},
                # tau set by hand to the paper's well: the operator's estimate is 5 % short
                law={
                    "mode": "paper_pi",
                    "setpoint": 30.0,
                    "derivative_window_s": window,
                    "tau": PAPER_TAU,
                },
            ),
            "can",
        )
        t, omega = run.records["t"], run.records["top_drive_speed"]
        return [float(np.ptp(omega[(t > a) & (t < a + 10.0)])) for a in (30.0, 80.0)]

    narrow, wide = swing(0.04), swing(0.1)
    assert narrow[1] > narrow[0] > 0.1  # growing
    assert wide[1] < 0.01


@pytest.mark.parametrize(("mode", "setpoint"), [("softspeed", 5.0), ("product", 3.0)])
def test_a_law_on_surface_signals_runs_through_the_real_runtime_and_links(mode, setpoint):
    """The controller's runtime (delay line, safety, the surface samples over the wire)
    holds what the compiled study loop holds: the baseline on surface data alone, and the
    product at the lowest request it is sold for."""
    run = run_virtual(
        _scenario(
            scenario={"duration_s": 60.0},
            law={"mode": mode, "setpoint": setpoint},
            loop={"rate_hz": 200.0},
        ),
        "can",
    )
    t, z = run.records["t"], run.records["bit_speed"]
    tail = t > 30.0
    assert np.all(z[tail] > 0.1)  # stick-free
    assert np.mean(z[tail]) == pytest.approx(setpoint, rel=0.01)
    sources = run.controller.core.source_counts
    assert sources["feedback"] > 0.9 * sum(sources.values())
