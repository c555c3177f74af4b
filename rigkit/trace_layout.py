"""What a run's ``.rrd`` files hold: every entity path with its meaning and unit, and the
blueprint both services send, so that either file opened alone shows the same views.

Values are SI (rad/s, N m, m) or milliseconds, as the unit column says; the viewer shows
each series under its label with the unit (a static ``SeriesLines`` name).
"""

from __future__ import annotations

ENTITIES: dict[str, tuple[str, str]] = {
    # path: (meaning, unit)
    "plant/bit_speed": ("bit speed z(t) of (3)", "rad/s"),
    "plant/top_drive_speed": ("top-drive speed Omega(t) as the drive turns", "rad/s"),
    "plant/torque_on_bit": ("torque on bit T(z) of (4)-(5)", "N m"),
    "plant/axial_y": ("axial variable y = Y - ROP t of (9)", "m"),
    "plant/surface_speed": ("string-top speed v(t)", "rad/s"),
    "plant/surface_torque": ("surface torque S(t) at the top of the string", "N m"),
    "plant/command": ("top-drive command the plant applies", "rad/s"),
    "controller/command": ("top-drive command the controller publishes", "rad/s"),
    "controller/u": ("law output u(t) of (26)", "rad/s"),
    "controller/request": ("the driller's requested bit speed in force", "rad/s"),
    "controller/z_delayed": ("z(t - tau) the law used", "rad/s"),
    "controller/zdot_delayed": ("z'(t - tau) the law used", "rad/s^2"),
    "controller/source": (
        "command source: 0 feedback, 1 extrapolated, 2 fallback, 3 stall guard, 4 start-up, "
        "5 hold, 6 handed back",
        "-",
    ),
    "controller/latency_ms": ("age of the newest bit-speed sample at the tick", "ms"),
    "controller/lateness_ms": ("loop tick's lateness against its deadline", "ms"),
    "controller/compute_ms": ("control computation time of the tick", "ms"),
    "controller/sample_latency_ms": ("latency of each accepted sample", "ms"),
    "controller/ssi": ("stick-slip severity over the status window (controller.status)", "-"),
    "controller/stick_fraction": ("share of the status window with the bit stuck", "-"),
    "controller/stick_slip_floor": (
        "the lowest bit speed held at this WOB, on the friction the law knows (controller.floor)",
        "rad/s",
    ),
    "controller/state": (
        "driller's state: 0 standby, 1 engaging, 2 active, 3 fallback, 4 fault",
        "-",
    ),
    "controller/alarms_active": ("alarms active (controller.alarms)", "-"),
    "controller/events": (
        "controller events, one entity per kind under it (controller/events/alarm_raised, "
        "refused, operator, state, fallback, stick, clock, ...: rigkit.events.EventKind)",
        "text",
    ),
    "plant/events": ("plant events (lease, deadman, faults)", "text"),
}

# what a driller calls the two top-of-string speeds in a plot's legend
STRING_TOP_LABEL = "string top (the rig's encoder)"  # plant/surface_speed
MOTOR_LABEL = "drive's motor variable Omega (3)"  # plant/top_drive_speed

BLUEPRINT: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "Bit speed and top drive [rad/s]",
        (
            "plant/bit_speed",
            "controller/request",
            "controller/stick_slip_floor",
            "plant/top_drive_speed",
            "controller/command",
            "controller/z_delayed",
        ),
    ),
    ("Torque on bit and surface torque [N m]", ("plant/torque_on_bit", "plant/surface_torque")),
    ("Axial y [m]", ("plant/axial_y",)),
    (
        "Stick-slip severity, state and alarms",
        (
            "controller/ssi",
            "controller/stick_fraction",
            "controller/state",
            "controller/alarms_active",
        ),
    ),
    ("Timing [ms]", ("controller/latency_ms", "controller/lateness_ms", "controller/compute_ms")),
)


def series_label(path: str) -> str:
    """The viewer's name of a series: its last path part and unit, e.g. ``bit_speed [rad/s]``."""
    unit = ENTITIES[path][1]
    return f"{path.rsplit('/', 1)[-1]} [{unit}]"
