"""``stickslip review``: a run's metrics, events, timing and latency, read from its ``.rrd`` files.

Everything comes from the Rerun recordings alone (no other file of the run is read), so
the review works on traces copied off a rig: the drilling metrics from
``plant/bit_speed`` and ``plant/axial_y`` (the keys of ``summary.json``), the events from
the text logs, and timing and latency statistics from the controller's series.  The PNG
dashboard is for people without the viewer.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from controller.process.stats import LATENCY_HISTOGRAM, LOOP_HISTOGRAM, DurationHistogram
from controller.runtime import SAMPLE_LATENCY_PATH
from controller.wire import CommandSource
from hil.review.rrd import RrdContents, read_rrd
from hil.studies.metrics import METRIC_KEYS, summarize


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
    return report, contents


def plot_dashboard(contents: RrdContents, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = contents.series
    panels = [
        ("speed [rad/s]", ["plant/bit_speed", "plant/top_drive_speed", "controller/command"]),
        ("torque on bit [N m]", ["plant/torque_on_bit"]),
        ("axial y [m]", ["plant/axial_y"]),
        ("timing [ms]", ["controller/latency_ms", "controller/lateness_ms"]),
    ]
    panels = [(label, [k for k in keys if k in s]) for label, keys in panels]
    panels = [(label, keys) for label, keys in panels if keys]
    fig, axes = plt.subplots(
        max(1, len(panels)), 1, figsize=(10, 2.4 * max(1, len(panels))), sharex=True, squeeze=False
    )
    for ax, (label, keys) in zip(axes[:, 0], panels, strict=False):
        for key in keys:
            t, v = s[key]
            ax.plot(t * 1e-9, v, lw=0.8, label=key)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    for t_ns, _, level, _text in contents.events:
        if level == "WARN":
            for ax in axes[:, 0]:
                ax.axvline(t_ns * 1e-9, color="tab:red", lw=0.5, alpha=0.4)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def format_text(report: dict[str, Any]) -> str:
    lines = [f"recordings: {', '.join(report['recording_ids'])}"]
    for d in report.get("damaged", []):
        lines.append(
            f"damaged: {d['path']}: read {d['bytes_read']} of {d['bytes_total']} bytes "
            "(torn: a crash, a full disk or a copy cut short)"
        )
    for key in (*METRIC_KEYS, "ticks"):
        if key in report:
            lines.append(f"{key:>16}: {report[key]}")
    for key in ("timing", "latency_ms", "sources"):
        if key in report:
            lines.append(f"{key:>16}: {report[key]}")
    lines.append(f"events ({len(report['events'])}):")
    lines += [
        f"  {e['t_s']:9.3f} s  {e['level']:<5} {e['source']}: {e['text']}" for e in report["events"]
    ]
    return "\n".join(lines)
