"""MWD samples checked against the surface signals: forged frames mixed into the real
stream are caught before they stall the bit, and the law reads surface sensing instead;
a clean run raises nothing."""

from __future__ import annotations

from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import scenario_from_mapping
from rigkit.wire import BitMeasurement, encode_mwd_frames

ATTACK_FROM_NS = 20_000_000_000


def _forger():
    """From 20 s, frames saying the bit turns at 16 rad/s, stamped now, as many as the
    real tool sends (200 Hz), with sequence numbers half a second ahead of the tool's: ones
    the repeat check has not seen (a forger who copied the tool's would be refused by it).
    Half the samples then say 16, and the law slows the real bit to suit them."""

    def tamper(t_ns, channel):
        if t_ns >= ATTACK_FROM_NS:
            for j in range(2):
                seq = (t_ns // 5_000_000 + 100 + j) % 256
                forged = BitMeasurement(t_ns - 30_000_000 + j * 2_500_000, seq, 16.0, 0.0, 0.0)
                channel.send(encode_mwd_frames(forged)[0])

    return tamper


def _run(plausibility, max_bit_acceleration=0.0):
    data = {
        "scenario": {"omega0": 10.0, "duration_s": 50.0},
        "law": {"mode": "product", "setpoint": 8.0},
        "safety": {
            "mwd_plausibility_rad_s": plausibility,
            "mwd_max_bit_acceleration_rad_s2": max_bit_acceleration,  # 0: this check off
        },
        "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.03},
        "clock": {"method": "none"},
        "loop": {"rate_hz": 100.0},
    }
    return run_virtual(scenario_from_mapping(data, "forged"), "can", tamper=_forger())


def test_forged_mwd_frames_are_caught_before_they_stall_the_bit():
    checked = _run(3.0)
    unchecked = _run(0.0)
    said = "bit speed from surface sensing: the MWD contradicts the surface signals"
    assert any(e.startswith(said) for _, e in checked.events)
    core = checked.controller.core
    assert core.counters()["surface_sensing_s"] > 20.0  # the attack's 30 s, less its finding
    assert core.source_counts["fallback"] == 0  # feedback never lost
    # without the check the forged 16 rad/s pulls the bit more than 5 % below its 8 rad/s
    assert unchecked.summary["bit_speed_mean"] < 0.95 * 8.0
    # with it the law reads the surface observer's bit instead: the bit turns at 8
    assert checked.summary["stick_fraction"] == 0.0
    assert abs(checked.summary["bit_speed_mean"] - 8.0) < 0.01 * 8.0


def test_the_jump_check_alone_refuses_samples_no_bit_could_follow():
    # 16 rad/s interleaved 2.5 ms from a real 8: 3200 rad/s^2, above the 1000 allowed
    run = _run(0.0, max_bit_acceleration=1000.0)
    assert run.controller.core.gate.rejected["implausible_jump"] > 1000
    assert run.summary["stick_fraction"] == 0.0
    assert abs(run.summary["bit_speed_mean"] - 8.0) < 0.01 * 8.0


def test_a_clean_run_raises_no_doubt(library_run):
    run = library_run("demo")
    counts = run.controller.core.counters()["mwd_plausibility"]
    assert counts["checked"] > 500 and counts["failed"] == 0
    assert run.controller.core.source_counts["fallback"] == 0
