"""``stickslip review``: a run's metrics, events, timing and latency, read from its ``.rrd`` files.

Everything comes from the Rerun recordings alone (no other file of the run is read), so
the review works on traces copied off a rig: the drilling metrics from
``plant/bit_speed`` and ``plant/axial_y``, and against the request in force
(``controller/request``) with ``plant/surface_torque`` (the keys of ``summary.json``,
computed as the summary computes them), the events from
the text logs, and timing and latency statistics from the controller's series.  The PNG
dashboard is for people without the viewer.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from controller.runtime import SAMPLE_LATENCY_PATH
from hil.evaluation.metrics import STICK_SPEED_RAD_S, request_in_force, summarize, tracking
from hil.review.rrd import RrdContents, read_rrd
from hil.units import SI, Units
from rigkit.events import EventKind
from rigkit.process.stats import LATENCY_HISTOGRAM, LOOP_HISTOGRAM, DurationHistogram
from rigkit.trace_layout import MOTOR_LABEL, STRING_TOP_LABEL
from rigkit.wire import CommandSource


def rrd_files(target: Path) -> list[Path]:
    if target.is_dir():
        files = sorted(target.glob("*.rrd"))
        if not files:
            raise FileNotFoundError(f"{target}: no .rrd files")
        return files
    if not target.exists():
        raise FileNotFoundError(f"{target}: no such file or directory")
    return [target]


def _stats(values_ms: np.ndarray, resolution_s: float, limit_s: float) -> dict[str, Any]:
    """The statistics the services report, computed the services' way (the same
    histogram), so that a review and the run's summary agree figure for figure."""
    histogram = DurationHistogram(resolution_s=resolution_s, limit_s=limit_s)
    for value in values_ms[np.isfinite(values_ms)]:
        histogram.add(float(value) * 1e-3)
    return histogram.summary()


def review(*targets: Path) -> tuple[dict[str, Any], RrdContents]:
    """One report from run directories and/or files, e.g. a service's rotated files."""
    contents = RrdContents()
    files = sorted({p for target in targets for p in rrd_files(Path(target))})
    for path in files:
        read_rrd(path, contents)
    report: dict[str, Any] = {
        "files": [str(p) for p in files],
        "recording_ids": sorted(set(contents.recording_ids)),
        "damaged": contents.damaged,  # torn files, read up to the damage
    }
    series = contents.series
    if "plant/bit_speed" in series and "plant/axial_y" in series:
        t_ns, z = series["plant/bit_speed"]
        _, y = series["plant/axial_y"]
        report.update(summarize(t_ns * 1e-9, z, y))
        if "controller/request" in series and "plant/surface_torque" in series:
            request_t, request = series["controller/request"]
            if request.size and np.all(request > 0.0):
                in_force = request_in_force(t_ns * 1e-9, request_t * 1e-9, request, request[0])
                torque = series["plant/surface_torque"][1]
                report.update(tracking(t_ns * 1e-9, z, torque, in_force))
    if "controller/command" in series:
        report["ticks"] = int(series["controller/command"][0].size)
        sources = series["controller/source"][1].astype(int)
        report["sources"] = {
            name: int(np.count_nonzero(sources == code))
            for code, name in CommandSource.NAMES.items()
        }
        lateness = series["controller/lateness_ms"][1]
        report["timing"] = {
            "lateness_ms": _stats(lateness, *LOOP_HISTOGRAM),
            "compute_ms": _stats(series["controller/compute_ms"][1], *LOOP_HISTOGRAM),
        }
        per_sample = series.get(SAMPLE_LATENCY_PATH, (None, np.zeros(0)))[1]
        report["latency_ms"] = _stats(per_sample, *LATENCY_HISTOGRAM)
    report["events"] = [
        {"t_s": t * 1e-9, "source": path, "level": level, "text": text}
        for t, path, level, text in contents.events
    ]
    raised = [
        e["text"].split()[2]
        for e in report["events"]
        if e["source"].rsplit("/", 1)[-1] == EventKind.ALARM_RAISED
    ]
    report["alarms_raised"] = {name: raised.count(name) for name in sorted(set(raised))}
    return report, contents


# the dashboard's legend: what each series is to a driller, and how it is drawn (the
# motor variable dashed under the command it follows, the bit on top)
DASHBOARD_SERIES: dict[str, tuple[str, dict[str, Any]]] = {
    "plant/top_drive_speed": (MOTOR_LABEL, {"color": "0.6", "ls": "--", "lw": 1.2}),
    "controller/command": ("command", {"color": "tab:purple", "lw": 0.7}),
    "plant/surface_speed": (STRING_TOP_LABEL, {"color": "tab:gray"}),
    "controller/stick_slip_floor": ("stick-slip floor", {"color": "tab:red", "ls": ":"}),
    "plant/bit_speed": ("bit", {"color": "tab:blue", "lw": 0.9}),
    "plant/torque_on_bit": ("on bit", {"color": "tab:red"}),
    "plant/surface_torque": ("surface", {"color": "tab:brown"}),
    "plant/axial_y": ("axial y", {"color": "tab:green"}),
    "controller/latency_ms": ("newest sample's age", {}),
    "controller/lateness_ms": ("loop lateness", {}),
}


def plot_dashboard(
    contents: RrdContents,
    path: Path,
    title: str,
    units: Units = SI,
    setpoint: float | None = None,
) -> None:
    """Speeds (with the request in force as the controller traced it, else ``setpoint``),
    torques, axial y and timing of a run from its traces; stick phases shaded, events
    marked, speeds and torques in ``units``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hil.plots.runs import event_room, mark_events, plain_axes, save_figure, shade_stuck

    s = contents.series
    k_speed, k_torque = units.speed[1], units.torque[1]
    panels = [
        (f"speed [{units.label('speed')}]", k_speed,
         ["plant/top_drive_speed", "controller/command", "plant/surface_speed",
          "controller/stick_slip_floor", "plant/bit_speed"]),
        (f"torque [{units.label('torque')}]", k_torque,
         ["plant/torque_on_bit", "plant/surface_torque"]),
        ("axial y [m]", 1.0, ["plant/axial_y"]),
        ("timing [ms]", 1.0, ["controller/latency_ms", "controller/lateness_ms"]),
    ]  # fmt: skip
    panels = [(label, k, [key for key in keys if key in s]) for label, k, keys in panels]
    panels = [(label, k, keys) for label, k, keys in panels if keys]
    fig, axes = plt.subplots(
        max(1, len(panels)),
        1,
        figsize=(10.5, 2.5 * max(1, len(panels))),
        sharex=True,
        squeeze=False,
    )
    bit = s.get("plant/bit_speed")
    for row, (ax, (label, factor, keys)) in enumerate(zip(axes[:, 0], panels, strict=False)):
        for key in keys:
            t, v = s[key]
            name, style = DASHBOARD_SERIES.get(key, (key.rsplit("/", 1)[-1], {}))
            ax.plot(t * 1e-9, v * factor, label=name, **{"lw": 0.8, **style})
        if row == 0 and "controller/request" in s:
            t, v = s["controller/request"]
            ax.step(t * 1e-9, v * k_speed, where="post", color="tab:orange", ls="--", lw=1.0,
                    label="requested")  # fmt: skip
        elif row == 0 and setpoint is not None:
            ax.axhline(setpoint * k_speed, color="tab:orange", ls="--", lw=1.0, label="requested")
        if bit is not None:
            shade_stuck(ax, bit[0] * 1e-9, bit[1] <= STICK_SPEED_RAD_S, label=row == 0)
        ax.set_ylabel(label)
        plain_axes(ax)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    events = [(t_ns * 1e-9, text) for t_ns, _, _, text in contents.events]
    mark_events(axes[:, 0], events)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    save_figure(fig, path, bottom=event_room(events))


def _spread(stats: dict[str, Any], unit: str) -> str:
    if not stats.get("count"):
        return "none recorded"
    return (
        f"{stats['count']} samples: p50 {stats['p50']:.3g} {unit}, p99 {stats['p99']:.3g}, "
        f"max {stats['max']:.3g}, mean {stats['mean']:.3g}"
    )


def format_text(report: dict[str, Any], units: Units = SI) -> str:
    """The report for a reader: a line a figure, with its unit (speeds in ``units``)."""
    speed = units.label("speed")

    def shown(value: float) -> str:
        return f"{units.show('speed', value):.4g}"

    files = report.get("files", [])
    lines = [f"run {', '.join(report['recording_ids'])} ({len(files)} files)"]
    for d in report.get("damaged", []):
        lines.append(
            f"damaged: {d['path']}: read {d['bytes_read']} of {d['bytes_total']} bytes "
            "(torn: a crash, a full disk or a copy cut short)"
        )
    if "bit_speed_mean" in report:
        ssi = report["ssi"]
        lines += [
            f"{'bit speed':>12}: mean {shown(report['bit_speed_mean'])} {speed}, min "
            f"{shown(report['bit_speed_min'])}, max {shown(report['bit_speed_max'])} over the "
            f"last {report['window_s']:.1f} s",
            f"{'stick-slip':>12}: {'YES' if report['stick_slip'] else 'no'} (stuck "
            f"{100 * report['stick_fraction']:.1f} % of the window), SSI "
            f"{'n/a (bit stalled)' if ssi is None else f'{ssi:.4f}'}",
            f"{'axial':>12}: peak-to-peak {report['axial_p2p']:.4g} m",
        ]
    if "bit_speed_error" in report:
        settle = report["settle_s"]
        torque = units.show("torque", report["peak_surface_torque"])
        lines += [
            f"{'request':>12}: mean off the request in force by "
            f"{100 * report['bit_speed_error']:+.2f} %, settled "
            f"{'never' if settle is None else f'after {settle:.2f} s'}, stuck "
            f"{report['stuck_s']:.2f} s",
            f"{'torque':>12}: peak surface {torque:.4g} {units.label('torque')}",
        ]
    if "ticks" in report:
        lines.append(f"{'ticks':>12}: {report['ticks']}")
    timing = report.get("timing", {})
    if "compute_ms" in timing:
        lines.append(f"{'compute':>12}: {_spread(timing['compute_ms'], 'ms')}")
    if "lateness_ms" in timing:
        lateness = timing["lateness_ms"]
        text = _spread(lateness, "ms") if lateness.get("count") else "none (lockstep: no deadlines)"
        lines.append(f"{'lateness':>12}: {text}")
    if "latency_ms" in report:
        lines.append(f"{'latency':>12}: {_spread(report['latency_ms'], 'ms')}")
    if "sources" in report:
        used = ", ".join(f"{k} {v}" for k, v in report["sources"].items() if v)
        lines.append(f"{'sources':>12}: {used or 'none'}")
    if report.get("alarms_raised"):
        said = ", ".join(f"{k} x{v}" for k, v in report["alarms_raised"].items())
        lines.append(f"{'alarms':>12}: {said}")
    lines.append(f"events ({len(report['events'])}):")
    lines += [
        f"  {e['t_s']:9.3f} s  {e['level']:<5} {e['source']}: {e['text']}" for e in report["events"]
    ]
    return "\n".join(lines)
