"""``product``: delayed bit-speed feedback on a top that matches the string's impedance.

The top drive commands the down-going torsional wave itself.  With phi' the up-going wave
measured at the top from surface speed and torque (:mod:`.terms`), the command

    Omega(t) = (psi(t) + Upsilon phi'(t)) / c                                (wave command)

makes the down-going wave leaving the top exactly psi(t) (BC (2) with the source (6)): the
top absorbs every wave coming up, so the neutral term Upsilon of (3) vanishes and the bit
sees b(t) = psi(t - tau) through a string that is, from the bit, a damper of impedance
zeta.  The bit's own equation then reads I_B z' = zeta (2 b - z) - T(z) (sec. 2), stable
wherever the Stribeck slope T'(z) > -zeta (z > 2.905 rad/s on the paper's well).

psi is chosen from the delay-compensated bit speed z(t - tau), z'(t - tau), as in (26):

    psi = z_ref / 2 + lambda T(z_ref) / (2 zeta) + I + K_p (z_ref - z(t - tau)) - K_d z'(t - tau),
    I'  = K_i (z_ref - z(t - tau)),

the first two terms the wave that holds the bit at z_ref in steady state (T of (4)-(5) on
the nominal well, scaled by the friction estimate lambda), I the integral action that
removes what the model misses.

Break-away: a stuck bit (z(t - tau) <= ``stick_threshold``) needs b above the static
torque W_ob R_b mu_sb / (2 zeta).  psi is set to ``preload`` times that level and ramped at
``ramp_rate`` until the bit slips, so the string is twisted no further than breaking the
bit free takes (the surface torque peaks at the static torque plus 2 zeta tau ramp_rate);
the wave the bit broke free on, psi 2 tau before the slip is seen, measures the friction:
lambda = b_break / b_break(nominal), which schedules the steady-state wave (WOB changes
scale friction as a whole).  After the slip psi returns at once to the steady-state wave,
which the bit approaches from above, without overshooting into the unstable range.

Friction identified online (in the spirit of Auriol, Aarsnes and Shor, "Self-tuning
torsional drilling model for real-time applications", ACC 2020): while the bit slides, its
torque balance at t - tau, I_B z' = zeta (2 b - z) - T(z) with b = z - phi'(t), gives the
friction it meets from what the top measures, T = zeta (z - 2 phi') - I_B z' (in steady
state the surface torque itself).  A bank of recursive least-squares fits, one per Stribeck
decay around the well's gamma_b / v_f (x 0.33, 0.6, 1, 1.67), fits T = c_b z + theta0 +
theta1 exp(-d z) with forgetting over ``identification_time_s`` (0: 4 tau) and a bounded
covariance; the decay that explains the torque best (half the error of the nominal one to
be preferred) gives the Stribeck slope at the request.  K_p is scheduled on the steeper of
that slope and the told shape's at the measured level lambda, the slower bit pole of the
two (:func:`proportional_gain`, within a factor 3 of the nominal gain): a steeper real
friction than the estimate's keeps the loop's crossover where it belongs, and a bit held at
one speed near the floor, where every decay fits the data alike, is not given the gain of
the one that happens to win.

A change of formation: a bit that sticks after sliding four round trips or more, with the
identifier's static friction 10 % or more above the last measured one, is on a new rock
the identifier met on the way in: psi goes at once to 0.95 of that friction's break-away
wave and ramps at three times ``ramp_rate``, so the bit is freed in about a second and the
string twisted no further than that takes.

A stick-slip cycle: a bit stuck again within four round trips of a break-away, the second
time or more, gets the request the law works to raised by a quarter of the driller's each
time (at most doubled), as a driller raises the rotary speed to get out of one; after
four round trips of sliding it comes back down by the request in eight round trips.  A
drive too slow to absorb a slip's wave (a heavy top on a torque limit) is how a bit gets
into such a cycle at a request it holds once it slides.

The drive: where ``[law] drive_torque_limit_n_m`` is known, the wave keeps the string's
torque at the top, zeta (psi - phi'), below 90 % of it, on the ramp and sliding alike.

On engagement the wave in force is kept (bumpless) and handed over to the law within
``handover_s``; while feedback is not running the law follows the top drive.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

from controller.laws.base import (
    S_GUARD,
    S_U,
    KernelLaw,
    LawContext,
    LawInputs,
    LawStep,
    Vec,
    register,
)
from rigkit.events import Event, EventKind
from rigkit.settings import Settings, SettingsError, setting
from rigkit.well import Well, sliding_bit_torque

(
    P_SETPOINT,
    P_ZETA,
    P_UPS,
    P_C,
    P_HOLD,
    P_BREAK,
    P_PRELOAD,
    P_RAMP,
    P_KP,
    P_KD,
    P_KI,
    P_TAU,
    P_STICK,
    P_MIN,
    P_MAX,
    P_HANDOVER,
    P_FRIC,
    P_BAND,
    P_LP,
    P_CB,
    P_DRY_C,
    P_DRY_S,
    P_DECAY,
    P_LAMBDA_T,
    P_CAP,
    P_SLIP,
    P_SLIP_HOLD,
    P_IB,
    P_WB,
    P_DETUNE,
    P_IRATIO,
    P_TSCALE,
    P_ID_T,
    P_ID_SPEED,
    P_ID_ACC,
    P_DRIVE_CAP,  # the drive's torque budget over zeta (psi - phi' below it)
    P_DECAYS,  # N_DECAYS candidate gamma_b / v_f of the friction identifier
) = range(37)
N_PARAMS = P_DECAYS + 4
(
    S_PSI,
    S_I,
    S_LAMBDA,
    S_OFFSET,
    S_RAMP_T,
    S_UP,
    S_START,
    S_SLIDE_T,
    S_APPROACH,
    S_STALL_T,
    S_SLIP_T,
    S_RAMP_LEVEL,
    S_ID_BEST,  # the identifier's block that explains the friction best
    S_KP,  # K_p scheduled on the identified friction
    S_RAMP_RATE,  # the break-away ramp in force
    S_SLIPS,  # break-aways so far
    S_RESTICKS,  # stuck again within RESTICK_ROUND_TRIPS of a break-away, so far
    S_BOOST,  # the request raised above the driller's to leave a stick-slip cycle
    S_ID,  # N_DECAYS blocks of ID_BLOCK: theta0, theta1, P00, P01, P11, error
) = range(2, 21)
N_DECAYS = 4
ID_BLOCK = 6
DECAY_FACTORS = (0.33, 0.6, 1.0, 1.67)  # the candidates around the nominal gamma_b / v_f
ID_PRIOR = 0.25  # the prior's spread, in units of the nominal static torque
ID_COVARIANCE_MAX = 4.0  # bounded covariance: no wind-up while the bit slides steadily
ID_ERROR_TIME_S = 2.0
NOMINAL_DECAY = 2  # DECAY_FACTORS[2] is the nominal well's own
ID_PREFERENCE = 0.5  # another decay is taken when its error is below this share of the best
LAMBDA_MIN, LAMBDA_MAX = 0.3, 3.0  # friction scale: what a WOB change can do
MIN_BAND_RAD_S = 0.5  # the band never narrower: near the floor a bit 0.3 rad/s short stalls
STALLED_SHARE = 0.1  # |z'| below this share of the band per s for 2 tau: not coming in
SLIP_MARGIN_S = 0.15
# on an observed bit speed (surface, fused) a stuck bit has slipped once z stays above half
# the request for 0.1 s: the observer's transients (tau off) must not count as slips, and a
# real break-away overshoots far beyond that
SLIP_SHARE = 0.5
SLIP_HOLD_S = 0.1


def slip_speed(context: LawContext) -> float:
    """Above this z a stuck bit has slipped: the stick threshold on the MWD's bit speed;
    on an observed one the larger of 3 thresholds and half the request."""
    if context.sensing == "mwd":
        return context.stick_threshold
    return max(
        3.0 * context.stick_threshold, SLIP_SHARE * context.setpoint
    )  # a slip this long after the first wave arrived was on the ramp


MAX_PHASE_DELAY = 0.9  # rad: the loop delay 2 tau may cost at most this much phase at crossover
DEFAULT_PHASE_DELAY = 0.6  # rad: the default bandwidth is where 2 tau costs this much phase
GAIN_PHASE = 1.0  # rad: |L(j w_b)| = w_b 2 tau / GAIN_PHASE (0.6 at the default bandwidth)
FRICTION_ROUND_TRIPS = 3.0  # the friction estimate's default time: this many round trips 2 tau
IDENTIFICATION_ROUND_TRIPS = 2.0  # the identifier's default memory, in round trips 2 tau
ID_MIN_SPEED_RAD_S = 0.5  # the identifier reads a sliding bit only
ID_MAX_ACCELERATION = 60.0  # rad/s^2: beyond this the waves' misalignment dominates
DRIVE_TORQUE_SHARE = 0.9  # the string torque asked of a drive of known limit, at most
GAIN_RANGE = 3.0  # the scheduled K_p stays within this factor of the nominal one
RESTICK_ROUND_TRIPS = 4.0  # stuck after sliding this many round trips: a change of rock
RESTICK_RISE = 1.1  # ... the identifier's friction this much above the measured one
RESTICK_PRELOAD = 0.95  # ... breaks away from this share of the identifier's static friction
RESTICK_RAMP = 3.0  # ... on a ramp this many times the tuning's
BOOST_CYCLE = 2.0  # stuck again this often within RESTICK_ROUND_TRIPS of a slip: a cycle ...
BOOST_STEP = 0.25  # ... and at each such stick the request goes up this share of the driller's
BOOST_MAX = 1.0  # ... to at most this share above the driller's
BOOST_HOLD_ROUND_TRIPS = 4.0  # sliding this long, the raised request comes back down ...
BOOST_RETURN_ROUND_TRIPS = 8.0  # ... by the driller's request in this many round trips


def loop_bandwidth(tuning: ProductTuning, context: LawContext) -> float:
    """w_b [rad/s]: the tuning's ``bandwidth``, or from the well's delay when it is 0,
    w_b = DEFAULT_PHASE_DELAY / (2 tau) (0.81 rad/s on the paper's well, 0.16 at 6 km)."""
    if tuning.bandwidth > 0.0:
        return tuning.bandwidth
    return DEFAULT_PHASE_DELAY / (2.0 * context.delay)


def bit_pole(well: Well, z: float) -> float:
    """(zeta + T'(z)) / I_B [1/s]: the bit's own rate at speed z under a matched top,
    negative below the speed where the Stribeck slope T'(z) reaches -zeta."""
    c = well.constants()
    wr = well.weight_on_bit_n * well.bit_radius_m
    decay = well.stribeck_decay / well.stribeck_velocity_rad_s
    slope = well.bit_viscous_damping_n_m_s - wr * (well.mu_static - well.mu_coulomb) * decay * (
        math.exp(-decay * abs(z))
    )
    return (c.impedance + slope) / well.bha_inertia_kg_m2


def proportional_gain(context: LawContext, bandwidth: float) -> float:
    """K_p = (w_b 2 tau / GAIN_PHASE) |j w_b + p| I_B / (2 zeta), w_b the ``bandwidth``.

    The loop is K_p (2 zeta / I_B) / (s + p) e^{-2 tau s}, p the bit's pole at z_ref
    (:func:`bit_pole`), so the gain is scheduled on the friction's slope at the request.
    |j w_b + p| I_B / (2 zeta) alone would put the crossover at w_b; the gain is detuned by
    the phase the round trip costs there (|L(j w_b)| = w_b 2 tau / GAIN_PHASE, 0.6 at the
    default bandwidth on any well), which the delay asks for: the P loop stays below 1 at
    crossover and the integral does the rest (a flat 0.8 rings on strings of 4 km and more,
    0.4 settles a 3 rad/s request on the paper's well 1.7 times slower)."""
    well = context.well
    pole = bit_pole(well, context.setpoint)
    plant_gain = 2.0 * well.constants().impedance / well.bha_inertia_kg_m2
    detuning = bandwidth * 2.0 * context.delay / GAIN_PHASE
    return detuning * math.hypot(bandwidth, pole) / plant_gain


@dataclass(frozen=True)
class ProductTuning(Settings):
    SECTION = "law.product"

    bandwidth: float = setting(
        0.0,
        unit="rad/s",
        ge=0.0,
        le=10.0,
        help="w_b of the bit-speed loop's K_p and K_i; 0: 0.6 / (2 tau), from the well",
    )
    integral_ratio: float = setting(
        0.25, ge=0.0, le=1.0, help="the PI zero as a share of the bandwidth"
    )
    kd: float = setting(0.0, unit="s", ge=0.0, le=1.0, help="derivative time on z'(t - tau)")
    preload: float = setting(
        0.9, ge=0.0, le=1.0, help="share of the break-away wave set at once on a stuck bit"
    )
    ramp_rate: float = setting(
        1.0, unit="rad/s^2", gt=0.0, le=100.0, help="the wave's ramp while the bit is stuck"
    )
    handover_s: float = setting(
        0.5, unit="s", gt=0.0, le=60.0, help="engagement: the wave in force fades out this fast"
    )
    integral_band: float = setting(
        0.1, gt=0.0, le=1.0, help="integrate within this share of the request"
    )
    absorb_bandwidth_hz: float = setting(
        10.0, unit="Hz", gt=0.0, le=100.0, help="low-pass corner of the measured up-going wave"
    )
    friction_time_s: float = setting(
        0.0,
        unit="s",
        ge=0.0,
        le=600.0,
        help="the friction estimate's time while sliding; 0: three round trips 6 tau",
    )
    torque_margin: float = setting(
        0.02, ge=0.0, le=1.0, help="surface torque cap above the measured break-away torque"
    )
    identification_time_s: float = setting(
        0.0,
        unit="s",
        ge=0.0,
        le=600.0,
        help="the friction identifier's memory; 0: two round trips 4 tau",
    )


@register
class ProductLaw(KernelLaw):
    name = "product"
    Tuning = ProductTuning
    STATE_SIZE = S_ID + N_DECAYS * ID_BLOCK
    reads_surface = True

    def __init__(self, tuning: ProductTuning, context: LawContext):
        super().__init__(tuning, context)
        self.state[S_LAMBDA] = 1.0
        terms = context.well.constants()
        coulomb = terms.coulomb_torque / terms.static_torque
        self.state[S_ID_BEST] = S_ID + NOMINAL_DECAY * ID_BLOCK
        self.state[S_KP] = self.params[P_KP]
        for k in range(N_DECAYS):
            block = S_ID + k * ID_BLOCK
            self.state[block : block + ID_BLOCK] = (
                coulomb,
                1.0 - coulomb,
                ID_PRIOR**2,
                0.0,
                ID_PRIOR**2,
                0.0,
            )

    @staticmethod
    def pack(tuning: ProductTuning, context: LawContext) -> Sequence[float]:
        terms = context.well.constants()
        well = context.well
        zeta = terms.impedance
        loop_delay = 2.0 * context.delay
        bandwidth = loop_bandwidth(tuning, context)
        if bandwidth * loop_delay > MAX_PHASE_DELAY:
            raise SettingsError(
                f"law.product.bandwidth: {bandwidth:g} rad/s is above the stable bound "
                f"{MAX_PHASE_DELAY:g} / (2 tau) = {MAX_PHASE_DELAY / loop_delay:.3g} rad/s "
                "for this well"
            )
        kp = proportional_gain(context, bandwidth)
        return (
            context.setpoint,
            zeta,
            terms.upsilon,
            terms.top_transmission,
            0.5 * context.setpoint,
            terms.static_torque / (2.0 * zeta),
            tuning.preload,
            tuning.ramp_rate,
            kp,
            kp * tuning.kd,
            kp * tuning.integral_ratio * bandwidth,
            context.delay,
            context.stick_threshold,
            context.min_speed,
            context.max_speed,
            tuning.handover_s,
            float(sliding_bit_torque(context.well, context.setpoint)) / (2.0 * zeta),
            tuning.integral_band,
            1.0 / (2.0 * math.pi * tuning.absorb_bandwidth_hz),
            well.bit_viscous_damping_n_m_s,
            terms.coulomb_torque,
            terms.static_torque - terms.coulomb_torque,
            well.stribeck_decay / well.stribeck_velocity_rad_s,
            tuning.friction_time_s or FRICTION_ROUND_TRIPS * loop_delay,
            2.0 * (1.0 + tuning.torque_margin),
            slip_speed(context),
            0.0 if context.sensing == "mwd" else SLIP_HOLD_S,
            well.bha_inertia_kg_m2,
            bandwidth,
            bandwidth * loop_delay / GAIN_PHASE * well.bha_inertia_kg_m2 / (2.0 * zeta),
            tuning.integral_ratio * bandwidth,
            terms.static_torque,
            tuning.identification_time_s or IDENTIFICATION_ROUND_TRIPS * loop_delay,
            max(3.0 * context.stick_threshold, ID_MIN_SPEED_RAD_S),
            ID_MAX_ACCELERATION,
            DRIVE_TORQUE_SHARE * context.drive_torque_limit / zeta
            if context.drive_torque_limit > 0.0
            else math.inf,
            *(
                factor * well.stribeck_decay / well.stribeck_velocity_rad_s
                for factor in DECAY_FACTORS
            ),
        )

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        s[S_UP] += (0.5 * (v - tq / p[P_ZETA]) - s[S_UP]) * dt / (p[P_LP] + dt)
        band = max(p[P_BAND] * p[P_SETPOINT], MIN_BAND_RAD_S)
        stuck = z <= p[P_STICK]
        if s[S_GUARD] > 0.5 and not stuck:  # observed: a slip must clear P_SLIP for a while
            s[S_SLIP_T] = s[S_SLIP_T] + dt if z > p[P_SLIP] else 0.0
            stuck = s[S_SLIP_T] < p[P_SLIP_HOLD]
        if stuck:
            if s[S_GUARD] < 0.5:
                s[S_GUARD] = 1.0
                s[S_RAMP_T] = 0.0
                s[S_SLIP_T] = 0.0
                s[S_OFFSET] = 0.0
                hold = p[P_HOLD] + s[S_LAMBDA] * p[P_FRIC]
                # the friction the identifier saw on the way in (a change of formation)
                best = int(s[S_ID_BEST])
                identified = min(max(s[best] + s[best + 1], LAMBDA_MIN), LAMBDA_MAX)
                level = s[S_LAMBDA] * p[P_BREAK]
                # a stuck bit reflects the wave whole: the top's torque in 2 tau is twice it
                top = 0.5 * p[P_CAP] * level
                # before any break-away the friction is the estimate's: preload less of it
                s[S_PSI] = max(s[S_PSI], min(max(p[P_PRELOAD] * level, hold), top))
                if s[S_SLIDE_T] < 2.0 * p[P_TAU]:  # stuck again at once: resume the ramp
                    s[S_PSI] = max(s[S_PSI], s[S_RAMP_LEVEL])
                # stuck after sliding a while on more friction than measured: the rock
                # changed, by how much is not known
                rerun = s[S_SLIDE_T] >= RESTICK_ROUND_TRIPS * 2.0 * p[P_TAU]
                if s[S_SLIPS] > 0.5 and not rerun:
                    s[S_RESTICKS] += 1.0
                    if s[S_RESTICKS] >= BOOST_CYCLE:  # a cycle: aim higher a while
                        s[S_BOOST] = min(
                            s[S_BOOST] + BOOST_STEP * p[P_SETPOINT], BOOST_MAX * p[P_SETPOINT]
                        )
                rerun = rerun and identified > RESTICK_RISE * s[S_LAMBDA]
                if rerun:  # the identifier met the new rock on the way in: preload near it
                    known = identified * p[P_BREAK]
                    s[S_PSI] = max(s[S_PSI], min(RESTICK_PRELOAD * known, 0.5 * p[P_CAP] * known))
                s[S_RAMP_RATE] = p[P_RAMP] * (RESTICK_RAMP if rerun else 1.0)
                s[S_START] = s[S_PSI]
                s[S_SLIDE_T] = 0.0
            else:
                s[S_RAMP_T] += dt
                s[S_PSI] = min(s[S_PSI] + s[S_RAMP_RATE] * dt, p[P_DRIVE_CAP] + s[S_UP])
            psi = s[S_PSI]
        else:
            if s[S_GUARD] > 0.5:  # the bit slipped tau ago, on the wave sent 2 tau ago
                s[S_GUARD] = 0.0
                s[S_SLIPS] += 1.0
                s[S_RAMP_LEVEL] = s[S_PSI]
                ramped = s[S_RAMP_T] - 2.0 * p[P_TAU] - p[P_SLIP_HOLD]
                seen = s[S_START] + s[S_RAMP_RATE] * max(ramped, 0.0)
                if ramped >= SLIP_MARGIN_S:  # it slipped on the ramp: seen is the static level
                    scale = seen / p[P_BREAK]
                else:  # it slipped on the first wave: the static level is at most that
                    scale = min(s[S_LAMBDA], seen / p[P_BREAK])
                s[S_LAMBDA] = min(max(scale, LAMBDA_MIN), LAMBDA_MAX)
                s[S_I] = 0.0
                s[S_APPROACH] = 1.0
            s[S_SLIDE_T] += dt
            if s[S_SLIDE_T] >= BOOST_HOLD_ROUND_TRIPS * 2.0 * p[P_TAU]:  # out of the cycle
                s[S_RESTICKS] = 0.0
                back = p[P_SETPOINT] * dt / (BOOST_RETURN_ROUND_TRIPS * 2.0 * p[P_TAU])
                s[S_BOOST] = max(s[S_BOOST] - back, 0.0)
            if z >= p[P_ID_SPEED] and abs(zdot) <= p[P_ID_ACC] and s[S_SLIDE_T] >= p[P_TAU]:
                # the bit's torque balance at t - tau, I_B z' = zeta (2 b - z) - T(z), with
                # b = z - phi'(t): the friction measured from what the top sees
                measured = p[P_ZETA] * (z - 2.0 * s[S_UP]) - p[P_IB] * zdot - p[P_CB] * z
                y = measured / p[P_TSCALE]
                forget = math.exp(-dt / p[P_ID_T])
                for k in range(N_DECAYS):
                    b0 = S_ID + k * ID_BLOCK
                    x1 = math.exp(-p[P_DECAYS + k] * z)
                    e = y - s[b0] - s[b0 + 1] * x1
                    px0 = s[b0 + 2] + s[b0 + 3] * x1
                    px1 = s[b0 + 3] + s[b0 + 4] * x1
                    gain = 1.0 / (forget + px0 + px1 * x1)
                    s[b0] += gain * px0 * e
                    s[b0 + 1] += gain * px1 * e
                    s[b0 + 2] = min((s[b0 + 2] - gain * px0 * px0) / forget, ID_COVARIANCE_MAX)
                    s[b0 + 4] = min((s[b0 + 4] - gain * px1 * px1) / forget, ID_COVARIANCE_MAX)
                    bound = math.sqrt(max(s[b0 + 2] * s[b0 + 4], 0.0))
                    s[b0 + 3] = min(max((s[b0 + 3] - gain * px0 * px1) / forget, -bound), bound)
                    s[b0 + 5] += (e * e - s[b0 + 5]) * dt / (ID_ERROR_TIME_S + dt)
                best = S_ID + NOMINAL_DECAY * ID_BLOCK
                for k in range(N_DECAYS):
                    b0 = S_ID + k * ID_BLOCK
                    if s[b0 + 5] < ID_PREFERENCE * s[best + 5]:
                        best = b0
                s[S_ID_BEST] = best
                # K_p on the identified Stribeck slope at the request (proportional_gain)
                x1 = math.exp(-p[P_DECAYS + (best - S_ID) // ID_BLOCK] * p[P_SETPOINT])
                slope = (
                    p[P_CB]
                    - p[P_TSCALE] * s[best + 1] * p[P_DECAYS + (best - S_ID) // ID_BLOCK] * x1
                )
                # ... and on the told shape at the measured level: the slower pole of the two
                told = p[P_CB] - s[S_LAMBDA] * p[P_DRY_S] * p[P_DECAY] * math.exp(
                    -p[P_DECAY] * p[P_SETPOINT]
                )
                pole = (p[P_ZETA] + min(slope, told)) / p[P_IB]
                s[S_KP] = min(
                    max(p[P_DETUNE] * math.hypot(p[P_WB], pole), p[P_KP] / GAIN_RANGE),
                    p[P_KP] * GAIN_RANGE,
                )
            steady = s[S_SLIDE_T] >= 2.0 * p[P_TAU] and abs(zdot) <= band
            if steady:  # sliding steadily: the surface torque is the bit's
                nominal = p[P_CB] * z + p[P_DRY_C] + p[P_DRY_S] * math.exp(-p[P_DECAY] * z)
                scale = min(max(tq / nominal, LAMBDA_MIN), LAMBDA_MAX)
                s[S_LAMBDA] += (scale - s[S_LAMBDA]) * dt / (p[P_LAMBDA_T] + dt)
            error = p[P_SETPOINT] + s[S_BOOST] - z
            # integrate near the request, or where the bit has stalled short of it
            if abs(zdot) <= STALLED_SHARE * band:
                s[S_STALL_T] += dt
            else:
                s[S_STALL_T] = 0.0
            stalled = s[S_STALL_T] >= 2.0 * p[P_TAU]
            integrate = abs(error) <= band or stalled
            if integrate:
                s[S_APPROACH] = 0.0
            # on the way in after a slip or engagement the steady-state wave alone brings the
            # bit to the request (the delayed P would overshoot); P fades in over 2 bands
            fade = 1.0
            if s[S_APPROACH] > 0.5:
                fade = min(max(2.0 - abs(error) / band, 0.0), 1.0)
            error = min(max(error, -band), band) * fade
            if integrate and p[P_MIN] < s[S_PSI] / p[P_C] < p[P_MAX]:
                s[S_I] += s[S_KP] * p[P_IRATIO] * error * dt
            psi = (
                p[P_HOLD]
                + 0.5 * s[S_BOOST]
                + s[S_LAMBDA] * p[P_FRIC]
                + s[S_I]
                + s[S_KP] * error
                - p[P_KD] * zdot
                + s[S_OFFSET]
            )
            s[S_OFFSET] -= s[S_OFFSET] * dt / (p[P_HANDOVER] + dt)
            # the top's torque zeta (psi - phi') stays below the measured break-away torque
            psi = min(psi, p[P_CAP] * s[S_LAMBDA] * p[P_BREAK] + s[S_UP])
            psi = min(psi, p[P_DRIVE_CAP] + s[S_UP])  # and within the drive's own limit
            s[S_PSI] = psi
        target = (psi + p[P_UPS] * s[S_UP]) / p[P_C]
        s[S_U] = target - p[P_SETPOINT]
        return target

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        upgoing = 0.5 * (v - tq / p[P_ZETA])
        s[S_UP] = upgoing
        psi_now = p[P_C] * command - p[P_UPS] * upgoing
        s[S_GUARD] = 0.0
        s[S_I] = 0.0
        s[S_SLIDE_T] = 0.0
        s[S_APPROACH] = 1.0
        s[S_PSI] = psi_now
        error = p[P_SETPOINT] - z
        law = p[P_HOLD] + s[S_LAMBDA] * p[P_FRIC] + s[S_KP] * error - p[P_KD] * zdot
        s[S_OFFSET] = psi_now - law

    def guard_event(self) -> str:
        return "break-away: bit stuck, ramping the string torque until it slips"

    def step(self, x: LawInputs) -> LawStep:
        """One period (:meth:`KernelLaw.step`), and an event when a stick-slip cycle
        raises the request the law works to, or when it is back at the driller's."""
        before = float(self.state[S_BOOST])
        step = super().step(x)
        after = float(self.state[S_BOOST])
        if after > before:
            said = (
                f"stick-slip cycle: aiming {after:.3g} rad/s above the request "
                f"{self.params[P_SETPOINT]:g} rad/s until the bit slides"
            )
        elif before > 0.0 and after == 0.0:
            said = f"stick-slip cycle left: back at the request {self.params[P_SETPOINT]:g} rad/s"
        else:
            return step
        return dataclasses.replace(step, events=(*step.events, Event(said, EventKind.GUARD)))

    def rescale_friction(self, ratio: float) -> None:
        """The WOB read changed by ``ratio``: the friction scale lambda and every decay's
        identified levels theta0, theta1 scale with it (friction is W_ob R_b mu), so the
        identifier keeps fitting one rock, not a WOB ramp mistaken for a Stribeck curve."""
        s = self.state
        s[S_LAMBDA] = min(max(s[S_LAMBDA] * ratio, LAMBDA_MIN), LAMBDA_MAX)
        for k in range(N_DECAYS):
            block = S_ID + k * ID_BLOCK
            s[block] *= ratio
            s[block + 1] *= ratio

    def fallback_speed(self) -> float:
        """The top-drive speed that holds the request in steady state, on the friction
        measured at the last break-away: z_ref + lambda T(z_ref) / c_a."""
        p, s = self.params, self.state
        hold = p[P_HOLD] + s[S_LAMBDA] * p[P_FRIC]
        return float((hold + p[P_UPS] * (p[P_HOLD] - s[S_LAMBDA] * p[P_FRIC])) / p[P_C])
