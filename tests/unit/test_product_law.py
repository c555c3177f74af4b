"""The ``product`` law step by step, against what its equations say the top drive must do.

Expectations are derived here from the well and the law's documented equations, not read
back from the law: in steady rotation the command is the rigid-rotation top-drive speed
z_ref + T(z_ref) / c_a (BC (2) with the bit's torque at the top); the up-going wave
phi' = (v - T_s / zeta) / 2 is low-passed at the absorb corner; a stuck bit gets preload
times the break-away wave W R mu_s / (2 zeta), ramped at ``ramp_rate``; the wave the bit
slipped on (2 tau before the slip is seen) measures the friction scale; the top's torque
zeta (psi - phi') never exceeds (1 + margin) times the break-away torque.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np
import pytest

from controller.laws import LawContext, LawInputs
from controller.laws.base import LAWS, KernelLaw, law_class, register
from controller.laws.product import (
    P_CB,
    P_DECAYS,
    P_IB,
    P_ID_T,
    P_KI,
    P_KP,
    P_LAMBDA_T,
    P_LP,
    P_TSCALE,
    P_ZETA,
    S_BOOST,
    S_I,
    S_ID,
    S_ID_BEST,
    S_KP,
    S_LAMBDA,
    S_PSI,
    S_UP,
    ProductLaw,
    ProductTuning,
    bit_pole,
    proportional_gain,
    slip_speed,
)
from rigkit.settings import SettingsError
from rigkit.well import Well, default_well, sliding_bit_torque

DT = 0.005
SETPOINT = 8.0
STICK = 0.5
WELL = default_well()
# v_f = 2 and a longer string: a rule written with v_f or L in the wrong place shows
OTHER_WELL = WELL.with_changes(
    stribeck_velocity_rad_s=2.0, length_m=1500.0, weight_on_bit_n=80_000.0, top_damping_n_m_s=1500.0
)


def _terms(well: Well) -> dict[str, float]:
    """The wave quantities of sec. 2, from the well's parameters."""
    zeta = math.sqrt(well.shear_modulus_pa * well.polar_moment_m4 * well.inertia_per_length_kg_m)
    ca = well.top_damping_n_m_s
    stiffness = well.shear_modulus_pa * well.polar_moment_m4
    wave_speed = math.sqrt(stiffness / well.inertia_per_length_kg_m)
    static = well.weight_on_bit_n * well.bit_radius_m * well.mu_static
    return {
        "zeta": zeta,
        "ca": ca,
        "ups": (ca - zeta) / (ca + zeta),  # reflection at the top
        "c": ca / (ca + zeta),  # share of the commanded speed the top sends down
        "tau": well.length_m / wave_speed,
        "level": static / (2.0 * zeta),  # the wave whose reflection breaks a stuck bit free
        "static": static,
    }


def _torque(well: Well, z: float) -> float:
    return float(sliding_bit_torque(well, z))


def _law(setpoint=SETPOINT, well=WELL, sensing="mwd", max_speed=120.0, **tuning) -> ProductLaw:
    context = LawContext(setpoint, STICK, 0.0, max_speed, well, sensing=sensing)
    return ProductLaw(ProductTuning(**tuning), context)


def _steady(well: Well, z: float, zdot: float = 0.0, dt: float = DT) -> LawInputs:
    """The string turning rigidly at z: the top at z, the bit's torque at the top."""
    return LawInputs(z, zdot, z, _torque(well, z), dt)


def _rigid_speed(well: Well, z: float, friction_scale: float = 1.0) -> float:
    return z + friction_scale * _torque(well, z) / well.top_damping_n_m_s


def _upgoing(well: Well, x: LawInputs) -> float:
    return 0.5 * (x.surface_speed - x.surface_torque / _terms(well)["zeta"])


def _command_for(well: Well, psi: float, upgoing: float) -> float:
    t = _terms(well)
    return (psi + t["ups"] * upgoing) / t["c"]


def _run(law: ProductLaw, x: LawInputs, seconds: float):
    steps = [law.step(x) for _ in range(round(seconds / x.dt))]
    return steps


# --- tuning rules ---------------------------------------------------------------------


@pytest.mark.parametrize("well", [WELL, OTHER_WELL], ids=["paper", "vf2"])
@pytest.mark.parametrize("z", [1.0, 4.0, -3.0])
def test_bit_pole_is_the_matched_bit_rate_with_the_stribeck_slope(well, z):
    h = 1e-5
    slope = (_torque(well, z + h) - _torque(well, z - h)) / (2 * h)
    expected = (_terms(well)["zeta"] + slope) / well.bha_inertia_kg_m2
    assert bit_pole(well, z) == pytest.approx(expected, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("well", [WELL, OTHER_WELL], ids=["paper", "vf2"])
@pytest.mark.parametrize("bandwidth", [0.3, 0.8])
def test_proportional_gain_is_the_crossover_gain_detuned_by_the_bandwidth(well, bandwidth):
    context = LawContext(SETPOINT, STICK, 0.0, 120.0, well)
    kp = proportional_gain(context, bandwidth)
    zeta, inertia = _terms(well)["zeta"], well.bha_inertia_kg_m2
    slope = (_torque(well, SETPOINT + 1e-5) - _torque(well, SETPOINT - 1e-5)) / 2e-5
    pole = (zeta + slope) / inertia
    loop = kp * (2 * zeta / inertia) / (1j * bandwidth + pole)
    tau = _terms(well)["tau"]
    assert abs(loop) == pytest.approx(bandwidth * 2 * tau, rel=1e-6)  # the round trip's phase
    assert abs(cmath.phase(loop)) < math.pi / 2  # a positive gain on the error


def test_the_bandwidth_bound_is_the_phase_the_loop_delay_may_cost():
    tau = _terms(WELL)["tau"]
    limit = 0.9 / (2 * tau)
    _law(bandwidth=0.99 * limit)
    with pytest.raises(SettingsError, match=r"law\.product\.bandwidth"):
        _law(bandwidth=1.01 * limit)


@pytest.mark.parametrize(
    ("name", "good", "bad"),
    [
        ("bandwidth", 10.0, -0.01),
        ("integral_ratio", 0.0, 1.01),
        ("kd", 1.0, -0.01),
        ("preload", 0.0, 1.01),
        ("ramp_rate", 100.0, 0.0),
        ("handover_s", 60.0, 0.0),
        ("integral_band", 1.0, 0.0),
        ("absorb_bandwidth_hz", 100.0, 0.0),
        ("friction_time_s", 600.0, -0.01),
        ("torque_margin", 0.0, 1.01),
    ],
)
def test_tuning_ranges_accept_their_bounds_and_refuse_past_them(name, good, bad):
    ProductTuning(**{name: good})
    with pytest.raises(SettingsError, match=rf"law\.product\.{name}"):
        ProductTuning(**{name: bad})


def test_slip_speed_on_mwd_is_the_stick_threshold_and_on_an_observer_the_larger_rule():
    def context(sensing, stick, setpoint):
        return LawContext(setpoint, stick, 0.0, 120.0, WELL, sensing=sensing)

    assert slip_speed(context("mwd", 0.5, 8.0)) == 0.5
    assert slip_speed(context("surface", 0.5, 8.0)) == 4.0  # half the request
    assert slip_speed(context("fused", 2.0, 8.0)) == 6.0  # three thresholds


# --- steady state and handover --------------------------------------------------------


@pytest.mark.parametrize("well", [WELL, OTHER_WELL], ids=["paper", "vf2"])
def test_steady_rotation_holds_the_rigid_rotation_speed(well):
    law = _law(well=well)
    x = _steady(well, SETPOINT)
    rigid = _rigid_speed(well, SETPOINT)
    law.start(rigid, x)
    steps = _run(law, x, 10.0)
    assert all(s.target == pytest.approx(rigid, abs=1e-9) for s in steps)
    assert all(s.u == pytest.approx(rigid - SETPOINT, abs=1e-9) for s in steps)
    assert not any(s.guarded or s.events for s in steps)
    assert law.fallback_speed() == pytest.approx(rigid, rel=1e-12)


def test_engagement_is_bumpless_and_hands_over_at_the_handover_time():
    law = _law(handover_s=0.5)
    x = _steady(WELL, SETPOINT)
    rigid = _rigid_speed(WELL, SETPOINT)
    law.start(rigid + 1.0, x)
    targets = [s.target for s in _run(law, x, 3.0)]
    assert targets[0] == pytest.approx(rigid + 1.0, abs=1e-9)  # the drive's own speed
    at = {t: targets[round(t / DT)] - rigid for t in (0.5, 1.0, 2.0)}  # the first at t = 0
    for t, excess in at.items():  # a first-order lag of 0.5 s (backward Euler: 1 % per s)
        assert excess == pytest.approx(math.exp(-t / 0.5), rel=0.025)
    assert at[2.0] < 0.02  # not a slower handover


@pytest.mark.parametrize(("corner_hz", "dt", "rel"), [(1.0, 0.001, 0.01), (2.0, 0.01, 0.08)])
def test_the_upgoing_wave_is_low_passed_at_the_absorb_corner(corner_hz, dt, rel):
    law = _law(absorb_bandwidth_hz=corner_hz)
    x = _steady(WELL, SETPOINT, dt=dt)
    rigid = _rigid_speed(WELL, SETPOINT)
    law.start(rigid, x)
    kick = 2.0  # the top speeds up: an up-going wave of 1 rad/s arrives
    moved = x._replace(surface_speed=x.surface_speed + kick)
    targets = [s.target for s in _run(law, moved, 0.5)]
    t = _terms(WELL)
    lag = 1.0 / (2 * math.pi * corner_hz)
    for share_of_lag in (0.3, 1.0, 2.5):  # backward Euler: a few % at dt = lag / 8
        steps = round(share_of_lag * lag / dt)
        expected = t["ups"] / t["c"] * 0.5 * kick * (1 - math.exp(-steps * dt / lag))
        assert targets[steps - 1] - rigid == pytest.approx(expected, rel=rel)


# --- break-away -------------------------------------------------------------------------


# the bit stuck; the top turning at 1 rad/s with half the static torque in the string
STUCK = LawInputs(0.0, 0.0, 1.0, 0.5 * _terms(WELL)["static"], DT)


def _stuck_law(command: float = 1.0, **tuning):
    law = _law(**tuning)
    law.start(command, STUCK)
    return law, STUCK


def test_a_stuck_bit_gets_the_preload_of_the_break_away_wave_then_the_ramp():
    law, x = _stuck_law(preload=0.9, ramp_rate=1.0)
    steps = _run(law, x, 1.0)
    t = _terms(WELL)
    psi0 = 0.9 * t["level"]
    up = _upgoing(WELL, x)
    assert steps[0].guarded and len(steps[0].events) == 1
    assert "break-away" in steps[0].events[0]
    assert all(s.guarded and not s.events for s in steps[1:])
    assert steps[0].target == pytest.approx(_command_for(WELL, psi0, up), rel=1e-9)
    slope = (steps[-1].target - steps[0].target) / ((len(steps) - 1) * DT)
    assert slope == pytest.approx(1.0 / t["c"], rel=1e-9)


def test_a_low_preload_starts_the_ramp_at_the_steady_state_wave():
    law, x = _stuck_law(preload=0.2)
    first = law.step(x)
    hold = SETPOINT / 2 + _torque(WELL, SETPOINT) / (2 * _terms(WELL)["zeta"])
    assert first.target == pytest.approx(_command_for(WELL, hold, _upgoing(WELL, x)), rel=1e-9)


def test_a_stuck_bit_is_never_twisted_past_the_break_away_torque_cap():
    # at a high request the steady-state wave is above what breaking free takes
    law = _law(setpoint=40.0, torque_margin=0.02)
    x = STUCK
    law.start(1.0, x)
    first = law.step(x)
    psi = 1.02 * _terms(WELL)["level"]
    assert first.target == pytest.approx(_command_for(WELL, psi, _upgoing(WELL, x)), rel=1e-9)


def test_a_wave_already_above_the_preload_is_kept():
    law, x = _stuck_law(command=30.0)
    up = _upgoing(WELL, x)
    psi_before = _terms(WELL)["c"] * 30.0 - _terms(WELL)["ups"] * up
    first = law.step(x)
    assert first.target == pytest.approx(_command_for(WELL, psi_before, up), rel=1e-9)


def _slip(law: ProductLaw, x: LawInputs, z: float = SETPOINT):
    """The bit slips; the surface signals as they were (the law reads them apart)."""
    return law.step(x._replace(z=z))


@pytest.mark.parametrize(
    ("stuck_s", "ramp_rate", "expected_scale"),
    [
        # slipped on the ramp: the wave 2 tau before the slip is the static level
        (3.0, 1.0, lambda t: (0.9 * t["level"] + 1.0 * (3.0 - DT - 2 * t["tau"])) / t["level"]),
        # slipped on the first wave: the static level is at most that
        (0.5, 1.0, lambda t: 0.9),
        (0.8, 1.0, lambda t: (0.9 * t["level"] + 1.0 * (0.8 - DT - 2 * t["tau"])) / t["level"]),
        # a friction far above the model's is clipped at 3
        (3.0, 50.0, lambda t: 3.0),
    ],
    ids=["on-ramp", "first-wave", "just-past-2tau", "clipped"],
)
def test_the_wave_the_bit_slipped_on_measures_the_friction(stuck_s, ramp_rate, expected_scale):
    law, x = _stuck_law(ramp_rate=ramp_rate)
    _run(law, x, stuck_s)
    slipped = _slip(law, x)
    assert not slipped.guarded
    scale = expected_scale(_terms(WELL))
    assert law.fallback_speed() == pytest.approx(_rigid_speed(WELL, SETPOINT, scale), rel=1e-9)
    # straight after the slip the steady-state wave on the measured friction, no P, no I
    hold = SETPOINT / 2 + scale * _torque(WELL, SETPOINT) / (2 * _terms(WELL)["zeta"])
    assert slipped.target == pytest.approx(_command_for(WELL, hold, _upgoing(WELL, x)), rel=1e-9)


def test_after_a_slip_p_fades_in_over_two_bands():
    band = 0.1 * SETPOINT
    kp = _kp()
    for over, fade in ((3.0, 0.0), (1.5, 0.5)):
        law, x = _stuck_law()
        _run(law, x, 0.5)  # slips on the first wave: friction scale 0.9
        step = _slip(law, x, SETPOINT + over * band)
        hold = SETPOINT / 2 + 0.9 * _torque(WELL, SETPOINT) / (2 * _terms(WELL)["zeta"])
        psi = hold - fade * kp * band
        assert step.target == pytest.approx(_command_for(WELL, psi, _upgoing(WELL, x)), rel=1e-9)


def test_stuck_again_at_once_resumes_the_ramp_where_it_was():
    law, x = _stuck_law()
    _run(law, x, 3.0)
    ramp_level = 0.9 * _terms(WELL)["level"] + 1.0 * (3.0 - DT)
    _run(law, x._replace(z=SETPOINT), 0.2)  # slid for less than 2 tau
    again = law.step(x)
    assert again.guarded and again.events
    expected = _command_for(WELL, ramp_level, _upgoing(WELL, x))
    assert again.target == pytest.approx(expected, rel=1e-9)


def test_stuck_again_after_sliding_starts_from_the_preload_on_the_new_friction():
    law, x = _stuck_law()
    _run(law, x, 0.5)  # friction scale 0.9
    _run(law, x._replace(z=SETPOINT, zdot=5.0), 1.0)  # not steady: no estimate update
    again = law.step(x)
    psi = 0.9 * 0.9 * _terms(WELL)["level"]
    assert again.target == pytest.approx(_command_for(WELL, psi, _upgoing(WELL, x)), rel=1e-9)


def _cycles(law: ProductLaw, x: LawInputs, count: int, slide_s: float = 1.0) -> list[str]:
    """``count`` times: stuck 0.5 s, then sliding at the request ``slide_s``; the events."""
    slide = x._replace(z=SETPOINT, zdot=0.0)
    said: list[str] = []
    for _ in range(count):
        said += [e for step in _run(law, x, 0.5) + _run(law, slide, slide_s) for e in step.events]
    return said


def test_a_stick_slip_cycle_raises_the_request_a_while_then_brings_it_back():
    law, x = _stuck_law()
    round_trip = 2.0 * _terms(WELL)["tau"]
    said = _cycles(law, x, 2)  # stuck at the start, then once again soon after a slip
    assert law.state[S_BOOST] == 0.0 and not [e for e in said if "stick-slip cycle" in e]
    said = _cycles(law, x, 1)  # stuck again soon after the next slip: a cycle
    assert law.state[S_BOOST] == pytest.approx(0.25 * SETPOINT)
    assert [e for e in said if "stick-slip cycle" in e] == [
        "stick-slip cycle: aiming 2 rad/s above the request 8 rad/s until the bit slides"
    ]
    slide = x._replace(z=SETPOINT, zdot=0.0)
    _run(law, slide, 5.0 * round_trip - 1.0)  # 5 round trips since the slip: half way back
    assert law.state[S_BOOST] == pytest.approx(0.125 * SETPOINT, abs=SETPOINT * DT / round_trip)
    said = [e for step in _run(law, slide, round_trip + 0.1) for e in step.events]
    assert law.state[S_BOOST] == 0.0
    assert said == ["stick-slip cycle left: back at the request 8 rad/s"]


def test_the_raised_request_goes_into_the_wave_and_the_error():
    law, x = _stuck_law()
    _cycles(law, x, 3)
    boost = law.state[S_BOOST]
    twin, _ = _stuck_law()
    twin.state[:] = law.state
    twin.state[S_BOOST] = 0.0
    slide = x._replace(z=SETPOINT, zdot=0.0)
    raised, plain = law.step(slide).target, twin.step(slide).target
    kp = law.state[S_KP]  # as this step scheduled it
    # the steady-state wave of the raised request, and its error, clipped to the 0.8 band
    # (a stalled bit is integrated: the integrals differ by one step of it)
    integral = law.state[S_I] - twin.state[S_I]
    expected = (0.5 * boost + kp * 0.8 + integral) / _terms(WELL)["c"]
    assert raised - plain == pytest.approx(expected, rel=1e-9)
    assert boost == pytest.approx(0.25 * SETPOINT) and integral > 0.0


def test_two_sticks_soon_after_slips_far_apart_are_not_a_cycle():
    law, x = _stuck_law()
    round_trip = 2.0 * _terms(WELL)["tau"]
    _cycles(law, x, 2)  # stuck at the start, then once again soon after the slip
    _run(law, x._replace(z=SETPOINT, zdot=0.0), 4.0 * round_trip)  # out of it: slid a while
    _cycles(law, x, 2)  # stuck after a long slide (not counted), then once soon after
    assert law.state[S_BOOST] == 0.0
    _cycles(law, x, 1)  # and once more: now a cycle
    assert law.state[S_BOOST] == pytest.approx(0.25 * SETPOINT)


def test_stuck_again_after_a_long_slide_is_a_change_of_rock_not_a_cycle():
    law, x = _stuck_law()
    round_trip = 2.0 * _terms(WELL)["tau"]
    _cycles(law, x, 4, slide_s=4.0 * round_trip + 0.5)
    assert law.state[S_BOOST] == 0.0


def test_an_observed_bit_speed_must_clear_the_slip_speed_for_a_while():
    law = _law(sensing="surface")
    x = STUCK
    law.start(1.0, x)
    _run(law, x, 0.5)
    below = _run(law, x._replace(z=3.0), 0.5)  # above the stick threshold, below z_ref / 2
    assert all(s.guarded for s in below)
    blips = _run(law, x._replace(z=5.0), 0.09)
    assert all(s.guarded for s in blips)
    _run(law, x._replace(z=1.0), 0.05)  # the observer's transient ends
    long_enough = _run(law, x._replace(z=5.0), 0.11)
    assert long_enough[-1].guarded is False
    assert all(s.guarded for s in long_enough[:19])


def test_on_the_mwd_any_speed_above_the_threshold_is_a_slip():
    law, x = _stuck_law()
    _run(law, x, 0.5)
    assert law.step(x._replace(z=STICK + 0.01)).guarded is False


# --- integral action and its guards -------------------------------------------------------


def _bandwidth(well: Well = WELL) -> float:
    """The default bandwidth: where the round trip 2 tau costs 0.6 rad of phase."""
    return 0.6 / (2.0 * _terms(well)["tau"])


def _kp(setpoint: float = SETPOINT) -> float:
    """K_p at the default bandwidth, checked on its own above."""
    return proportional_gain(LawContext(setpoint, STICK, 0.0, 120.0, WELL), _bandwidth())


def _ki(setpoint: float = SETPOINT) -> float:
    return _kp(setpoint) * 0.25 * _bandwidth()  # integral_ratio times the bandwidth


def _slope(targets, t0, t1):
    i0, i1 = round(t0 / DT), round(t1 / DT)
    return (targets[i1] - targets[i0]) / ((i1 - i0) * DT)


def test_integral_action_within_the_band():
    law = _law()
    x = _steady(WELL, SETPOINT - 0.4)  # half a band short
    law.start(_rigid_speed(WELL, SETPOINT), x)
    targets = [s.target for s in _run(law, x, 10.5)]
    assert _slope(targets, 8.0, 10.0) == pytest.approx(_ki() * 0.4 / _terms(WELL)["c"], rel=1e-5)


def test_no_integral_outside_the_band_while_the_bit_is_coming_in():
    law = _law()
    x = _steady(WELL, SETPOINT - 1.2, zdot=0.1)  # above 10 % of the 0.8 band per s
    law.start(_rigid_speed(WELL, SETPOINT), x)
    targets = [s.target for s in _run(law, x, 10.5)]
    assert abs(_slope(targets, 8.0, 10.0)) < 1e-6  # the handover's last e^-16


def test_a_bit_stalled_short_of_the_band_is_integrated_at_the_band():
    law = _law()
    x = _steady(WELL, SETPOINT - 1.2)  # z' = 0: stalled
    law.start(_rigid_speed(WELL, SETPOINT), x)
    targets = [s.target for s in _run(law, x, 10.5)]
    assert _slope(targets, 8.0, 10.0) == pytest.approx(_ki() * 0.8 / _terms(WELL)["c"], rel=1e-5)


def test_anti_windup_freezes_the_integral_when_the_wave_is_past_the_drive_range():
    law = _law(max_speed=15.0)  # the steady-state wave needs psi / c = 19 rad/s
    x = _steady(WELL, SETPOINT - 0.4)
    law.start(_rigid_speed(WELL, SETPOINT), x)
    targets = [s.target for s in _run(law, x, 10.5)]
    assert abs(_slope(targets, 8.0, 10.0)) < 1e-6  # the handover's last e^-16


def test_the_torque_cap_holds_while_sliding():
    law = _law(torque_margin=0.02)
    x = _steady(WELL, SETPOINT)
    law.start(40.0, x)  # a handover wave far above the cap
    step = law.step(x)
    t = _terms(WELL)
    up = _upgoing(WELL, x)
    psi = 1.02 * t["static"] / t["zeta"] + up  # zeta (psi - phi') = 1.02 W R mu_s
    assert step.target == pytest.approx(_command_for(WELL, psi, up), rel=1e-9)


# --- the friction estimate while sliding --------------------------------------------------


@pytest.mark.parametrize(
    ("ratio", "expected", "lag", "rel"),
    [(1.5, 1.5, 2.0, 2e-3), (0.1, 0.3, 2.0, 2e-3), (5.0, 3.0, 2.0, 2e-3), (1.5, 1.5, 0.05, 0.05)],
)
def test_steady_sliding_tracks_the_surface_torque_with_its_time_constant(ratio, expected, lag, rel):
    law = _law(friction_time_s=lag)
    x = _steady(WELL, SETPOINT)
    x = x._replace(surface_torque=ratio * x.surface_torque)
    law.start(_rigid_speed(WELL, SETPOINT), x)
    tau = _terms(WELL)["tau"]
    # the estimate starts once the bit has slid for 2 tau, then is first order in 2 s
    _run(law, x, 2 * tau)
    _run(law, x, lag)
    moved = law.fallback_speed() - _rigid_speed(WELL, SETPOINT)
    _run(law, x, 30.0)
    settled = law.fallback_speed()
    assert settled == pytest.approx(_rigid_speed(WELL, SETPOINT, expected), rel=1e-4)
    share = 1 - math.exp(-1.0)  # one time constant (backward Euler: 3 % at dt = lag / 10)
    whole = _rigid_speed(WELL, SETPOINT, expected) - _rigid_speed(WELL, SETPOINT)
    assert moved == pytest.approx(share * whole, rel=rel)


# --- the seam ---------------------------------------------------------------------------


def test_retarget_repacks_for_the_new_request_and_keeps_the_state():
    law = _law()
    x = _steady(WELL, SETPOINT)
    law.start(_rigid_speed(WELL, SETPOINT), x)
    _run(law, x, 1.0)
    state = law.state.copy()
    law.retarget(12.0)
    assert law.context.setpoint == 12.0
    assert (law.state == state).all()
    assert law.fallback_speed() == pytest.approx(_rigid_speed(WELL, 12.0), rel=1e-12)
    assert law.params[0] == 12.0 and law.params[4] == 6.0  # z_ref and z_ref / 2


def test_a_law_is_found_by_name_and_an_unknown_name_lists_the_registered():
    assert law_class("product") is ProductLaw
    with pytest.raises(ValueError, match=r"unknown law 'nope'; registered: .*paper.*product"):
        law_class("nope")


def test_a_law_without_a_dataclass_tuning_is_refused():
    class Broken(KernelLaw):
        name = "broken"
        Tuning = dict

    with pytest.raises(TypeError, match="law 'broken': Tuning must be a dataclass"):
        register(Broken)
    assert "broken" not in LAWS


# --- boundaries and the paths the tests above do not take -----------------------------------


def test_the_bandwidth_bound_is_inclusive_and_its_refusal_gives_the_bound():
    tau = _terms(WELL)["tau"]
    loop_delay = 2 * LawContext(SETPOINT, STICK, 0.0, 120.0, WELL).delay
    edge = 0.9 / loop_delay
    while edge * loop_delay > 0.9:
        edge = math.nextafter(edge, 0.0)
    while math.nextafter(edge, 2.0) * loop_delay <= 0.9:
        edge = math.nextafter(edge, 2.0)
    assert edge * loop_delay <= 0.9
    _law(bandwidth=edge)  # exactly at the bound: accepted
    with pytest.raises(SettingsError, match=rf"= {0.9 / (2 * tau):.3g} rad/s for this well"):
        _law(bandwidth=math.nextafter(edge, 2.0) * 1.001)


def test_the_break_away_event_names_itself():
    law, x = _stuck_law()
    (event,) = law.step(x).events
    assert event.startswith("break-away: bit stuck")


def test_a_bit_exactly_at_the_stick_threshold_is_stuck():
    law, x = _stuck_law()
    assert law.step(x._replace(z=STICK)).guarded


def test_an_observed_slip_counts_from_the_stuck_entry_and_needs_z_above_the_slip_speed():
    law = _law(sensing="surface")
    x = STUCK
    law.start(1.0, x)
    assert law.step(x).guarded  # stuck: the slip timer starts from zero
    at_once = _run(law, x._replace(z=5.0), 0.11)
    assert all(s.guarded for s in at_once[:19]) and not at_once[-1].guarded
    again = _law(sensing="surface")
    again.start(1.0, x)
    again.step(x)
    at_the_slip_speed = _run(again, x._replace(z=4.0), 0.5)  # z = z_ref / 2: not above it
    assert all(s.guarded for s in at_the_slip_speed)


def test_engagement_is_bumpless_with_an_error_and_a_derivative_term():
    law = _law(kd=0.5)
    z, zdot = SETPOINT - 0.4, 0.3  # within the band, turning
    x = LawInputs(z, zdot, 9.0, 6000.0, DT)
    law.start(12.0, x)
    first = law.step(x)
    step_of_i = _ki() * 0.4 * DT / _terms(WELL)["c"]
    assert first.target == pytest.approx(12.0 + step_of_i, abs=1e-9)


def test_the_derivative_term_brakes_a_rising_bit():
    kd = 0.5
    x = _steady(WELL, SETPOINT - 0.4, zdot=0.3)
    targets = {}
    for name, gain in (("pd", kd), ("p", 0.0)):
        law = _law(kd=gain)
        law.start(_rigid_speed(WELL, SETPOINT), x)
        targets[name] = _run(law, x, 10.0)[-1].target
    kp = _kp()
    expected = -kp * kd * 0.3 / _terms(WELL)["c"]
    assert targets["pd"] - targets["p"] == pytest.approx(expected, rel=1e-4)


def test_p_fades_right_after_engagement_too():
    band = 0.1 * SETPOINT
    kp = _kp()
    x = _steady(WELL, SETPOINT - 1.5 * band, zdot=0.5)  # coming in, not stalled
    law = _law()
    law.start(_rigid_speed(WELL, SETPOINT), x)
    settled = _run(law, x, 10.0)[-1].target
    hold = SETPOINT / 2 + _torque(WELL, SETPOINT) / (2 * _terms(WELL)["zeta"])
    psi = hold + 0.5 * kp * band  # fade 2 - 1.5 = 0.5 on the clipped error
    assert settled == pytest.approx(_command_for(WELL, psi, _upgoing(WELL, x)), rel=1e-6)


def test_a_just_stalled_bit_waits_two_tau_before_integrating():
    tau = _terms(WELL)["tau"]
    law = _law(handover_s=0.01)
    coming = _steady(WELL, SETPOINT - 1.2, zdot=0.1)  # 0.1 > 10 % of the 0.8 band per s
    law.start(_rigid_speed(WELL, SETPOINT), coming)
    assert abs(_slope([s.target for s in _run(law, coming, 3.0)], 2.0, 2.95)) < 1e-7
    stalled = [s.target for s in _run(law, coming._replace(zdot=0.0), 3.0)]
    assert abs(_slope(stalled, 0.2, 2 * tau - 0.05)) < 1e-7
    rising = _slope(stalled, 2 * tau + 0.05, 3 * tau - 0.05)
    assert rising == pytest.approx(_ki() * 0.8 / _terms(WELL)["c"], rel=1e-6)


def test_at_the_band_edge_the_error_is_integrated_and_the_bit_steady():
    setpoint = 10.0  # band = 1.0 exactly, z' = band exactly
    law = _law(setpoint=setpoint, handover_s=0.01, friction_time_s=0.05)
    x = LawInputs(9.0, 1.0, 9.0, 2.0 * _torque(WELL, 9.0), DT)
    law.start(_rigid_speed(WELL, setpoint), x)
    targets = [s.target for s in _run(law, x, 4.0)]
    # K_p on the told shape at twice the level: the same as on twice the WOB
    doubled = WELL.with_changes(weight_on_bit_n=2.0 * WELL.weight_on_bit_n)
    ki = proportional_gain(LawContext(setpoint, STICK, 0.0, 120.0, doubled), _bandwidth())
    ki *= 0.25 * _bandwidth()
    # steady at z' = band: the friction estimate went to 2, so the wave moved by T / zeta
    assert law.fallback_speed() == pytest.approx(_rigid_speed(WELL, setpoint, 2.0), rel=1e-6)
    assert _slope(targets, 2.0, 3.9) == pytest.approx(ki * 1.0 / _terms(WELL)["c"], rel=1e-6)


def test_a_stalled_bit_exactly_at_the_stall_rate_is_stalled():
    law = _law(setpoint=10.0, handover_s=0.01)
    x = _steady(WELL, 8.5, zdot=0.1)  # 10 % of the 1.0 band per s, exactly
    law.start(_rigid_speed(WELL, 10.0), x)
    targets = [s.target for s in _run(law, x, 3.0)]
    assert _slope(targets, 1.5, 2.9) == pytest.approx(_ki(10.0) / _terms(WELL)["c"], rel=1e-6)


def test_a_law_registers_by_name():
    @dataclass(frozen=True)
    class Fixed:
        speed: float = 5.0

    class FixedLaw(KernelLaw):
        name = "fixed-for-test"
        Tuning = Fixed

    try:
        assert register(FixedLaw) is FixedLaw
        assert LAWS["fixed-for-test"] is FixedLaw
        assert law_class("fixed-for-test") is FixedLaw
    finally:
        LAWS.pop("fixed-for-test", None)


def test_an_unknown_law_lists_the_registered_ones_comma_separated():
    with pytest.raises(ValueError) as refused:
        law_class("nope")
    listed = str(refused.value).split("registered: ")[1].split(", ")
    assert listed == sorted(LAWS)


@pytest.mark.parametrize("length_m", [300.0, 1172.0, 6000.0])
def test_the_default_tuning_follows_the_well(length_m):
    """bandwidth 0: 0.6 / (2 tau); friction_time_s 0: three round trips; both in the
    well's own delay, so that a string of any length gets its own gains."""
    well = WELL.with_changes(length_m=length_m)
    tau = _terms(well)["tau"]
    law = _law(well=well)
    context = LawContext(SETPOINT, STICK, 0.0, 120.0, well)
    assert law.params[P_KP] == pytest.approx(proportional_gain(context, 0.6 / (2 * tau)))
    assert law.params[P_KI] == pytest.approx(law.params[P_KP] * 0.25 * 0.6 / (2 * tau))
    assert law.params[P_LAMBDA_T] == pytest.approx(6.0 * tau)
    assert _law(well=well, friction_time_s=1.5).params[P_LAMBDA_T] == 1.5
    assert _law(well=well, bandwidth=0.1).params[P_KP] == pytest.approx(
        proportional_gain(context, 0.1)
    )


# --- the friction identifier, a change of formation, the drive's budget ------------------

STEEP = WELL.with_changes(mu_static=0.9, mu_coulomb=0.36, stribeck_decay=0.9 * 0.3 / 0.9)


def _sliding_on(plant: Well, t: float, dt: float = DT) -> LawInputs:
    """A bit sliding at z(t) = 7 + 5 sin(t / 2) on ``plant``'s friction, as the top sees it:
    the up-going wave phi' = (zeta z - I_B z' - T(z)) / (2 zeta), the top at z."""
    zeta = _terms(plant)["zeta"]
    z, zdot = 7.0 + 5.0 * math.sin(0.5 * t), 2.5 * math.cos(0.5 * t)
    up = (zeta * z - plant.bha_inertia_kg_m2 * zdot - _torque(plant, z)) / (2.0 * zeta)
    return LawInputs(z, zdot, z, zeta * (z - 2.0 * up), dt)


def _slide(law: ProductLaw, plant: Well, seconds: float, start: float = 0.0) -> None:
    law.start(_rigid_speed(WELL, SETPOINT), _sliding_on(plant, start))
    for k in range(round(seconds / DT)):
        law.step(_sliding_on(plant, start + k * DT))


def _scheduled_gain(plant: Well) -> float:
    """K_p of the tuning rule on ``plant``'s own Stribeck slope at the request."""
    context = LawContext(SETPOINT, STICK, 0.0, 120.0, plant)
    return proportional_gain(context, 0.6 / (2.0 * _terms(WELL)["tau"]))


def test_on_the_told_friction_the_identifier_keeps_the_nominal_gain():
    law = _law()
    _slide(law, WELL, 20.0)
    assert law.state[S_KP] == pytest.approx(law.params[P_KP], rel=1e-3)
    assert int(law.state[S_ID_BEST]) == S_ID + 2 * 6  # the nominal decay explains it


def test_a_steeper_friction_is_identified_and_the_gain_scheduled_on_its_slope():
    law = _law()
    _slide(law, STEEP, 30.0)
    expected = _scheduled_gain(STEEP)
    assert abs(law.params[P_KP] / expected - 1.0) > 0.5  # the nominal slope is far off
    assert law.state[S_KP] == pytest.approx(expected, rel=0.05)
    assert int(law.state[S_ID_BEST]) == S_ID  # the decay x0.33, the steep one's 0.3 s/rad


FLAT = WELL.with_changes(mu_static=0.6)  # a smaller Stribeck drop than told


def test_a_flatter_friction_than_told_keeps_the_gain_of_the_told_shape_at_its_level():
    # the flatter slope would ask for more gain; the told shape's slower pole keeps it lower
    law = _law(setpoint=3.5)
    _slide(law, FLAT, 30.0)
    level = WELL.with_changes(weight_on_bit_n=law.state[S_LAMBDA] * WELL.weight_on_bit_n)
    told = proportional_gain(LawContext(3.5, STICK, 0.0, 120.0, level), _bandwidth())
    assert law.state[S_KP] == pytest.approx(told, rel=1e-6)
    flat = proportional_gain(LawContext(3.5, STICK, 0.0, 120.0, FLAT), _bandwidth())
    assert flat > 1.5 * told


def test_the_identifier_reads_a_sliding_bit_only():
    law = _law()
    law.start(1.0, STUCK)
    before = law.state.copy()
    _run(law, STUCK._replace(z=0.3, surface_torque=9000.0), 2.0)  # below its 0.5 rad/s
    assert law.state[S_ID : S_ID + 24] == pytest.approx(before[S_ID : S_ID + 24], abs=0.0)


@pytest.mark.parametrize(("z", "read"), [(1.4, False), (1.6, True)])
def test_the_identifier_reads_above_three_times_the_stick_threshold(z, read):
    # the stick threshold 0.5 rad/s: the identifier reads from 1.5 rad/s (0.5 at the least)
    law = _law()
    law.start(1.0, STUCK)
    sliding = STUCK._replace(z=z, surface_speed=z, surface_torque=9000.0)
    _run(law, sliding, 1.0)
    before = law.state[S_ID : S_ID + 24].copy()
    _run(law, sliding, 0.1)
    assert (law.state[S_ID : S_ID + 24] != before).any() == read


def _decelerating_on(plant: Well, t: float) -> LawInputs:
    """The bit slowing from 10 rad/s at 30 rad/s^2 on ``plant``'s friction (t from 0)."""
    zeta = _terms(plant)["zeta"]
    z, zdot = 10.0 - 30.0 * t, -30.0
    up = (zeta * z - plant.bha_inertia_kg_m2 * zdot - _torque(plant, z)) / (2.0 * zeta)
    return LawInputs(z, zdot, z, zeta * (z - 2.0 * up), DT)


def _stuck_after_sliding(seconds: float, rock: Well) -> tuple[ProductLaw, list[float]]:
    """The law and its targets over 0.5 s once the bit sticks, after sliding ``seconds`` on
    the told friction and coming to a stop on ``rock``'s (as a change of formation stops
    it)."""
    law = _law()
    _slide(law, WELL, seconds)
    for k in range(round(0.3 / DT)):
        law.step(_decelerating_on(rock, k * DT))
    return law, [s.target for s in _run(law, STUCK, 0.5)]


def _ramp_after_sliding(seconds: float, rock: Well) -> float:
    """psi's ramp once the bit sticks (:func:`_stuck_after_sliding`)."""
    _, stuck = _stuck_after_sliding(seconds, rock)
    return (stuck[-1] - stuck[-21]) / (20 * DT) * _terms(WELL)["c"]


def test_stuck_after_sliding_into_more_friction_breaks_away_three_times_faster():
    heavier = WELL.with_changes(weight_on_bit_n=1.4 * WELL.weight_on_bit_n)
    assert _ramp_after_sliding(4.0, heavier) == pytest.approx(3.0, rel=1e-6)
    assert _ramp_after_sliding(4.0, WELL) == pytest.approx(1.0, rel=1e-6)  # the same rock
    assert _ramp_after_sliding(1.5, heavier) == pytest.approx(1.0, rel=1e-6)  # < 8 tau slid


def test_a_change_of_rock_breaks_away_from_near_the_friction_the_identifier_met():
    heavier = WELL.with_changes(weight_on_bit_n=1.4 * WELL.weight_on_bit_n)
    law, stuck = _stuck_after_sliding(4.0, heavier)
    best = int(law.state[S_ID_BEST])
    identified = law.state[best] + law.state[best + 1]
    assert identified == pytest.approx(1.4, rel=0.1)  # the static friction it slowed on
    psi0 = 0.95 * identified * _terms(WELL)["level"]
    ramped = 3.0 * (len(stuck) - 1) * DT  # then the ramp, three times the tuning's
    assert law.state[S_PSI] == pytest.approx(psi0 + ramped, rel=1e-9)
    same, _ = _stuck_after_sliding(4.0, WELL)
    assert same.state[S_PSI] < 0.8 * law.state[S_PSI]  # on the rock it knows, the usual preload


def test_a_known_drive_limit_caps_the_string_torque_at_the_top():
    limit = 0.8 * _terms(WELL)["static"]  # below what the ramp would reach
    context = LawContext(SETPOINT, STICK, 0.0, 120.0, WELL, drive_torque_limit=limit)
    law = ProductLaw(ProductTuning(ramp_rate=20.0), context)
    law.start(1.0, STUCK)
    targets = [s.target for s in _run(law, STUCK, 3.0)]
    cap = 0.9 * limit / _terms(WELL)["zeta"] + _upgoing(WELL, STUCK)
    assert max(targets) == pytest.approx(_command_for(WELL, cap, _upgoing(WELL, STUCK)), rel=1e-9)
    free = _law(ramp_rate=20.0)
    free.start(1.0, STUCK)
    assert max(s.target for s in _run(free, STUCK, 3.0)) > max(targets)


def test_the_identifier_starts_on_the_told_friction_with_its_stated_prior():
    # every decay's block: theta = (mu_cb / mu_sb, 1 - mu_cb / mu_sb) in units of the told
    # static torque, covariance ID_PRIOR^2 = 0.25^2 on the diagonal, no correlation, no error
    law = _law()
    ratio = WELL.mu_coulomb / WELL.mu_static
    for k in range(4):
        block = law.state[S_ID + 6 * k : S_ID + 6 * k + 6]
        assert block.tolist() == pytest.approx([ratio, 1.0 - ratio, 0.0625, 0.0, 0.0625, 0.0])
    assert law.state[S_ID_BEST] == S_ID + 2 * 6  # the nominal decay, before any reading


def test_the_identifier_recovers_an_exact_friction_and_keeps_its_covariance_sound():
    # the law told a well with real viscous damping; the plant the same but 30 % more WOB:
    # the nominal decay's model is then exact, theta = 1.3 (mu_cb / mu_sb, 1 - mu_cb / mu_sb)
    # (a Stribeck velocity of 2 rad/s: the decays are gamma_b / v_f)
    told = WELL.with_changes(
        bit_viscous_damping_n_m_s=400.0, stribeck_decay=0.9, stribeck_velocity_rad_s=2.0
    )
    plant = told.with_changes(weight_on_bit_n=1.3 * told.weight_on_bit_n)
    law = _law(well=told)
    law.start(_rigid_speed(told, SETPOINT), _sliding_on(plant, 0.0))
    for k in range(round(24.0 / DT)):  # three periods of the slide: z from 2 to 12 rad/s
        law.step(_sliding_on(plant, k * DT))
    ratio = told.mu_coulomb / told.mu_static
    nominal = law.state[S_ID + 12 : S_ID + 18]
    # within 0.3 %: where three periods of the slide bring the estimate
    assert nominal[:2].tolist() == pytest.approx([1.3 * ratio, 1.3 * (1.0 - ratio)], rel=3e-3)
    p00, p01, p11, error = nominal[2:]
    assert 0.0 < p00 <= 4.0 and 0.0 < p11 <= 4.0 and p01 * p01 <= p00 * p11 * (1 + 1e-9)
    assert error < 1e-6  # (0.1 % of the static torque)^2: the exact model leaves none
    others = [law.state[S_ID + 6 * k + 5] for k in (0, 1, 3)]
    assert min(others) > 10.0 * error  # the other decays cannot explain it
    assert law.state[S_ID_BEST] == S_ID + 12


def test_one_identifier_step_is_the_textbook_recursive_least_squares():
    # each decay's model y = theta . (1, exp(-decay z)): K = P x / (lambda + x'P x),
    # theta += K e, P = (P - K x'P) / lambda, lambda = exp(-dt / T_id); its error's mean
    # square low-passed over 2 s.  y: the bit's friction from the top, I_B z' = zeta (2 b -
    # z) - T(z), in units of the told static torque, on the up-going wave low-passed
    told = WELL.with_changes(bit_viscous_damping_n_m_s=400.0)
    plant = told.with_changes(weight_on_bit_n=1.3 * told.weight_on_bit_n)
    law = _law(well=told)
    _slide(law, plant, 12.0)
    before, p = law.state.copy(), law.params
    now = _sliding_on(plant, 12.0)
    law.step(now)
    z, zdot = now.z, now.zdot
    wave = 0.5 * (now.surface_speed - now.surface_torque / p[P_ZETA])
    up = before[S_UP] + (wave - before[S_UP]) * DT / (p[P_LP] + DT)
    y = (p[P_ZETA] * (z - 2.0 * up) - p[P_IB] * zdot - p[P_CB] * z) / p[P_TSCALE]
    forget = math.exp(-DT / p[P_ID_T])
    for k in range(4):
        b0 = S_ID + 6 * k
        theta = before[b0 : b0 + 2]
        cov = np.array([[before[b0 + 2], before[b0 + 3]], [before[b0 + 3], before[b0 + 4]]])
        x = np.array([1.0, math.exp(-p[P_DECAYS + k] * z)])
        e = y - theta @ x
        gain = cov @ x / (forget + x @ cov @ x)
        cov_next = (cov - np.outer(gain, x @ cov)) / forget
        error = before[b0 + 5] + (e * e - before[b0 + 5]) * DT / (2.0 + DT)
        expected = [*(theta + gain * e), cov_next[0, 0], cov_next[0, 1], cov_next[1, 1], error]
        assert law.state[b0 : b0 + 6].tolist() == pytest.approx(expected, rel=1e-9, abs=1e-15)
        assert abs(before[b0 + 3]) > 1e-6  # a correlated covariance: every term counts
