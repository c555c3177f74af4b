"""What a calibration writes: ``well.toml``, ``report.json``, ``report.md``, ``replay.csv``
and the figures (``overlay.png``, ``loops.png``, ``periods.png``, ``friction.png``)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hil.calibration.calibrate import IDENTIFIABLE, Calibration
from hil.calibration.cleaning import CleanLog
from hil.calibration.cycles import COMPARED, cycle_periods
from hil.calibration.log_export import write_csv
from rigkit.well import WELL_KEYS, well_toml, well_value


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def report_data(calibration: Calibration, out: Path) -> dict[str, Any]:
    """``report.json``: the keys the module's docstring and ``docs/calibration.md`` name."""
    c = calibration
    friction, string, top, refinement = c.friction, c.string, c.top, c.refinement
    fit: dict[str, Any] = {
        "r2_fit": friction.r2_fit if friction else None,
        "r2_holdout": friction.r2_holdout if friction else None,
        "glitch_fraction": c.cleaned.glitch_fraction,
        "stalls": [{"start_s": a, "end_s": b} for a, b in c.cleaned.stalls],
        "verdict": c.verdict(),
        "fit_window_s": list(c.fit_window),
        "holdout_window_s": list(c.holdout_window) if c.holdout_window else None,
        "glitch_fraction_by_channel": {ch: float(m.mean()) for ch, m in c.cleaned.glitches.items()},
        "filter_cutoff_hz": c.cleaned.cutoff_hz,
        "steady_from_s": c.cleaned.steady_from_s,
    }
    if friction is not None:
        fit["friction"] = {
            "scaled_by_wob": friction.scaled_by_wob,
            "slip_samples_fit": friction.samples_fit,
            "slip_samples_holdout": friction.samples_holdout,
            "torque_lag_s": friction.torque_lag_s,
        }
    if string is not None:
        fit["string"] = string.details()
    if top is not None:
        fit["top"] = {
            "damping_n_m_s": top.damping_n_m_s,
            "omega0_rad_s": top.omega0_rad_s,
            "r2": top.r2,
        }
    if refinement is not None:
        fit["refinement"] = {
            "loss_start": refinement.loss_start,
            "loss": refinement.loss,
            "log_scatter": refinement.scatter,
            "replays": refinement.evaluations,
            "moved": refinement.moved,
        }
    prior = c.request.prior
    data = {
        "identified": c.identified,
        "intervals": {k: list(v) for k, v in c.intervals.items()},
        "fit": fit,
        "omega0": c.omega0,
        "log": c.log_stats,
        "replay": c.replay_stats,
        "errors": c.errors,
        "direct": c.direct,
        "prior": {k: well_value(prior, k) for k in IDENTIFIABLE},
        "kept_from_prior": [k for k in WELL_KEYS if k not in c.identify],
        "statistics_window_s": list(c.stats_window),
        "source": c.log.source,
        "seed": c.request.seed,
        "steps": c.steps,
        "replay_command": (
            f"stickslip replay {c.log.source} --well {out / 'well.toml'} "
            f"--omega0 {c.omega0!r} --out {out / 'replay'}"
        ),
    }
    return _finite(data)


def _number(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.5g}"
    return str(value)


def _stalls(stalls: list[dict[str, float]]) -> str:
    return ", ".join(f"{s['start_s']:.3g}-{s['end_s']:.3g} s" for s in stalls) or "none"


def report_markdown(data: dict[str, Any]) -> str:
    fit = data["fit"]
    lines = [
        f"# Calibration of {data['source']}",
        "",
        f"**Verdict: {fit['verdict']}**",
        "",
        f"Fit window {fit['fit_window_s'][0]:g}-{fit['fit_window_s'][1]:g} s; statistics on "
        f"{data['statistics_window_s'][0]:g}-{data['statistics_window_s'][1]:g} s "
        f"({'held out' if fit['holdout_window_s'] else 'the fit window'}).  Replay at "
        f"Omega0 = {data['omega0']:.5g} rad/s.",
        "",
        "## Identified",
        "",
        "| well key | identified | 95 % interval | prior |",
        "|---|---|---|---|",
    ]
    for key, value in data["identified"].items():
        interval = data["intervals"].get(key)
        shown = f"{_number(interval[0])} to {_number(interval[1])}" if interval else "-"
        lines.append(
            f"| `{key}` | {_number(value)} | {shown} | {_number(data['prior'].get(key))} |"
        )
    lines += [
        "",
        "Kept from the prior (not seen by this log): "
        + ", ".join(f"`{k}`" for k in data["kept_from_prior"])
        + ".",
        "",
        "## Fit",
        "",
        f"- friction R^2: {_number(fit['r2_fit'])} on the fit window, "
        f"{_number(fit['r2_holdout'])} held out",
        f"- glitches: {100 * fit['glitch_fraction']:.2f} % of samples",
        f"- stalls excluded: {_stalls(fit['stalls'])}",
        "",
        "## Log and replay",
        "",
        "| statistic | log | replay | error |",
        "|---|---|---|---|",
    ]
    for key in COMPARED:
        error = data["errors"].get(key)
        shown = (
            "-"
            if error is None
            else (f"{error:+.4f}" if key == "stick_fraction" else f"{100 * error:+.2f} %")
        )
        lines.append(
            f"| {key} | {_number(data['log'].get(key))} | "
            f"{_number(data['replay'].get(key))} | {shown} |"
        )
    lines += ["", "## Steps", ""] + [f"1. {step}" for step in data["steps"]]
    lines += ["", "Replay it:", "", "```", data["replay_command"], "```", ""]
    return "\n".join(lines)


def replay_table(replay: CleanLog) -> dict[str, np.ndarray]:
    return {"time": replay.t, **replay.log.channels}


def write_figures(calibration: Calibration, out: Path) -> None:
    from hil.calibration import figures as plots

    c = calibration
    window = c.stats_window
    plots.overlay(
        c.cleaned, c.replay, window, out / "overlay.png", f"{c.log.source}: log and replay"
    )
    if "torque_on_bit" in c.cleaned.filtered:
        plots.loops(c.cleaned, c.replay, window, out / "loops.png")
    plots.period_histogram(
        cycle_periods(c.cleaned, window), cycle_periods(c.replay, window), out / "periods.png"
    )
    if c.friction is not None:
        plots.friction_curve(c, out / "friction.png")


def write_calibration(calibration: Calibration, out: Path) -> dict[str, Any]:
    """Every output, into ``out`` (made if missing)."""
    out.mkdir(parents=True, exist_ok=True)
    data = report_data(calibration, out)
    (out / "well.toml").write_text(
        well_toml(
            calibration.well, f"Calibrated from {calibration.log.source} (stickslip calibrate)"
        )
    )
    (out / "report.json").write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    (out / "report.md").write_text(report_markdown(data))
    write_csv(replay_table(calibration.replay), out / "replay.csv")
    write_figures(calibration, out)
    return data
