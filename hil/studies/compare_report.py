"""What ``stickslip compare`` writes: ``compare.json``, ``compare.md`` and the plots.

The table reads as a driller would say it: ``stall`` (the bit never turns), ``stick-slip
N %`` (stuck that share of the last half), ``N rad/s slow`` (stick-free but more than 5 %
off the request), else the stick-slip severity ``SSI``, with the mean's error when it is
more than 1 % off.  The verdict checks the product
against the figures it must reach (:func:`verdict`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil.evaluation.signals import Signals
from hil.studies.compare import ROW_KEYS, TRACE_SETPOINT
from hil.studies.names import BASELINES, CASE_NAMES

ON_TARGET = 0.01  # |mean - request| / request for "holds the request"
FAR_OFF = 0.05  # beyond this the table says how far off the mean is
SSI_FLOOR = 0.005
SETTLE_RATIO = 1.0
PEAK_RATIO = 1.05
# where the product must be stick-free at 5 and 10 rad/s whatever the baselines do: every
# case but the nominal one (held to the full figures), the steepest friction, the step of
# WOB, the paper's disturbance, the heavy top drive and the torque-limited drive
NOT_STICK_FREE_CASES = ("nominal", "fric_steep", "wob_step", "dist_paper", "inertia", "tlim")
STICK_FREE_CASES = tuple(name for name in CASE_NAMES if name not in NOT_STICK_FREE_CASES)


def verdict_cell(row: dict[str, Any]) -> str:
    if row["bit_speed_mean"] <= 0.1:
        return "stall"
    if not row["stick_free"]:
        return f"stick-slip {100.0 * row['stick_fraction']:.0f} %"
    error = row["bit_speed_error"]
    if abs(error) > FAR_OFF:
        return f"{abs(error) * row['setpoint']:.2g} rad/s {'slow' if error < 0 else 'fast'}"
    cell = f"SSI {row['ssi']:.3f}"
    return cell if abs(error) <= ON_TARGET else f"{cell} ({100.0 * error:+.1f} %)"


def holds(row: dict[str, Any]) -> bool:
    """Stick-free with the mean within 1 % of the request."""
    return bool(row["stick_free"]) and abs(row["bit_speed_error"]) <= ON_TARGET


def _by(rows: Sequence[dict[str, Any]], case: str) -> dict[tuple[str, float], dict[str, Any]]:
    return {(r["label"], r["setpoint"]): r for r in rows if r["case"] == case}


def verdict(rows: Sequence[dict[str, Any]], law: str = "product") -> list[dict[str, Any]]:
    """The figures ``law`` must reach, per case and setpoint present in ``rows``:

    * nominal, from 3.0 rad/s up: it holds the request (stick-free, mean within 1 %), and
      against the best stick-free baseline its SSI is no worse (or below 0.005), it settles
      no later than the baseline and its peak surface torque is no more than 5 % above the
      baseline's;
    * ``dist_paper`` from 3.5 rad/s up: it holds the request;
    * the robustness cases of :data:`STICK_FREE_CASES` at 5 and 10 rad/s: stick-free (the
      others are reported; :func:`dominance` holds the product to the baselines in all).

    Each check is a row with ``required`` False where the figure is only reported.
    """
    checks = []
    for case in dict.fromkeys(r["case"] for r in rows):
        table = _by(rows, case)
        for setpoint in sorted({z for (_, z) in table}):
            ours = table.get((law, setpoint))
            if ours is None:
                continue
            check: dict[str, Any] = {"case": case, "setpoint": setpoint}
            if case == "nominal":
                check["required"] = setpoint >= 3.0
                check["holds"] = holds(ours)
                check.update(_against_baselines(ours, table, setpoint))
            elif case == "dist_paper":
                check["required"] = setpoint >= 3.5
                check["holds"] = holds(ours)
            else:
                check["required"] = setpoint in (5.0, 10.0) and case in STICK_FREE_CASES
                check["stick_free"] = bool(ours["stick_free"])
            checks.append(check)
    return checks


def _against_baselines(
    ours: dict[str, Any], table: dict[tuple[str, float], dict[str, Any]], setpoint: float
) -> dict[str, bool]:
    rivals = [
        table[(b, setpoint)]
        for b in BASELINES
        if (b, setpoint) in table and table[(b, setpoint)]["stick_free"]
    ]
    if not rivals:
        return {}
    best_ssi = min(r["ssi"] for r in rivals)
    settles = [r["settle_s"] for r in rivals if r["settle_s"] is not None]
    best_peak = min(r["peak_surface_torque"] for r in rivals)
    return {
        "ssi": ours["ssi"] is not None and (ours["ssi"] <= best_ssi or ours["ssi"] < SSI_FLOOR),
        "settle": not settles
        or (ours["settle_s"] is not None and ours["settle_s"] <= SETTLE_RATIO * min(settles)),
        "peak": ours["peak_surface_torque"] <= PEAK_RATIO * best_peak,
    }


CHECK_KEYS = ("holds", "stick_free", "ssi", "settle", "peak")
DOMINANCE_PEAK_RATIO = 1.05


def dominance(rows: Sequence[dict[str, Any]], label: str = "product") -> list[dict[str, Any]]:
    """Where the row ``label`` falls short of the baselines, per case and setpoint: where
    some baseline holds the request (stick-free, within 1 %), ``label`` must too; it must
    settle no later than the earliest-settling stick-free baseline, and peak no more than
    5 % above the lowest peak surface torque among the stick-free baselines.  An empty
    list: it dominates."""
    exceptions = []
    for case in dict.fromkeys(r["case"] for r in rows):
        table = {(r["label"], r["setpoint"]): r for r in rows if r["case"] == case}
        for setpoint in sorted({z for (_, z) in table}):
            ours = table.get((label, setpoint))
            rivals = [
                table[(b, setpoint)]
                for b in BASELINES
                if (b, setpoint) in table and table[(b, setpoint)]["stick_free"]
            ]
            if ours is None or not rivals:
                continue
            where = {"case": case, "setpoint": setpoint}
            exceptions += [{**where, **e} for e in _shortfalls(ours, rivals)]
    return exceptions


def _shortfalls(ours: dict[str, Any], rivals: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    holding = [r["label"] for r in rivals if holds(r)]
    if holding and not holds(ours):
        out.append(_shortfall("holds", verdict_cell(ours), "holds", holding[0]))
    settled = [r for r in rivals if r["settle_s"] is not None]
    if settled:
        first = min(settled, key=lambda r: r["settle_s"])
        if ours["settle_s"] is None or ours["settle_s"] > first["settle_s"]:
            out.append(_shortfall("settle_s", ours["settle_s"], first["settle_s"], first["label"]))
    lowest = min(rivals, key=lambda r: r["peak_surface_torque"])
    peak, best = ours["peak_surface_torque"], lowest["peak_surface_torque"]
    if peak > DOMINANCE_PEAK_RATIO * best:
        out.append(_shortfall("peak_surface_torque", peak, best, lowest["label"]))
    return out


def _shortfall(what: str, ours: Any, best: Any, baseline: str) -> dict[str, Any]:
    return {"what": what, "ours": ours, "best": best, "baseline": baseline}


def passed(check: dict[str, Any]) -> bool:
    return all(check[k] for k in CHECK_KEYS if k in check)


def comparison(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``compare.json``: every row, and whether the product (on surface sensing) dominates
    the baselines (:func:`dominance`), with the exceptions where it does not; the same for
    each wired-pipe row and each WOB-assist row (``wob_assist``)."""
    exceptions = dominance([r for r in rows if not r.get("wob_assist")])
    out: dict[str, Any] = {
        "rows": [{k: r[k] for k in ROW_KEYS} for r in rows],
        "product_dominates": not exceptions,
        "exceptions": exceptions,
    }
    for label in dict.fromkeys(r["label"] for r in rows if r["sensing"] != "surface"):
        wired = dominance(rows, label)
        out.setdefault("wired_pipe", {})[label] = {"dominates": not wired, "exceptions": wired}
    for label in dict.fromkeys(r["label"] for r in rows if r.get("wob_assist")):
        assisted = dominance(rows, label)
        out.setdefault("wob_assist", {})[label] = {
            "dominates": not assisted,
            "exceptions": assisted,
        }
    return out


def write_json(rows: Sequence[dict[str, Any]], out: Path) -> Path:
    path = out / "compare.json"
    path.write_text(json.dumps(comparison(rows), indent=2) + "\n")
    return path


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def markdown(rows: Sequence[dict[str, Any]], header: str) -> str:
    lines = ["# Head-to-head: our laws against the rigs' soft-torque systems\n", header, ""]
    setpoints = sorted({r["setpoint"] for r in rows})
    for case in dict.fromkeys(r["case"] for r in rows):
        table = _by(rows, case)
        lines += [f"## {case}", ""]
        lines.append(
            "| requested bit speed [rad/s] | " + " | ".join(f"{z:g}" for z in setpoints) + " |"
        )
        lines.append("|---" * (len(setpoints) + 1) + "|")
        for law in dict.fromkeys(r["label"] for r in rows):
            cells = [verdict_cell(table[(law, z)]) if (law, z) in table else "" for z in setpoints]
            lines.append(f"| {law} | " + " | ".join(cells) + " |")
        lines.append("")
    checks = verdict(rows)
    if checks:
        lines += ["## Verdict for `product`", ""]
        lines.append("| case | setpoint | required | " + " | ".join(CHECK_KEYS) + " | passed |")
        lines.append("|---" * (len(CHECK_KEYS) + 4) + "|")
        for c in checks:
            row_cells = " | ".join(_fmt(c.get(k)) for k in CHECK_KEYS)
            lines.append(
                f"| {c['case']} | {c['setpoint']:g} | {_fmt(c['required'])} | {row_cells} "
                f"| {_fmt(passed(c))} |"
            )
        lines.append("")
    exceptions = dominance(rows)
    lines += ["## Does `product` dominate the baselines?", ""]
    lines.append(
        "Where a baseline holds the request, the product must too; it must settle no later "
        "than the first stick-free baseline to settle, and peak no more than 5 % above the "
        "lowest peak among them.  "
        + ("It does, in every case and at every request." if not exceptions else "Not here:")
    )
    if exceptions:
        lines += ["", "| case | setpoint | what | product | best baseline | which |"]
        lines.append("|---" * 6 + "|")
        for e in exceptions:
            lines.append(
                f"| {e['case']} | {e['setpoint']:g} | {e['what']} | {_fmt(e['ours'])} "
                f"| {_fmt(e['best'])} | {e['baseline']} |"
            )
    lines += ["", "## Every run", ""]
    lines.append("| " + " | ".join(ROW_KEYS) + " |")
    lines.append("|---" * len(ROW_KEYS) + "|")
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[k]) for k in ROW_KEYS) + " |")
    return "\n".join(lines) + "\n"


def write_plots(
    rows: Sequence[dict[str, Any]], traces: dict[str, Signals], out: Path
) -> list[Path]:
    """SSI and the mean's error against the request per controller (nominal case), and
    the bit-speed traces at 5 rad/s."""
    from hil.plots.runs import plt, save_figure  # the Agg backend, set there

    paths = []
    nominal = [r for r in rows if r["case"] == "nominal"]
    if nominal:
        fig, (ax_ssi, ax_err) = plt.subplots(1, 2, figsize=(12, 4.5))
        for law in dict.fromkeys(r["label"] for r in nominal):
            mine = sorted((r for r in nominal if r["label"] == law), key=lambda r: r["setpoint"])
            z = [r["setpoint"] for r in mine]
            ssi = [max(r["ssi"], 1e-4) if r["ssi"] is not None else float("nan") for r in mine]
            err = [100.0 * r["bit_speed_error"] for r in mine]
            line = ax_ssi.plot(z, ssi, marker="o", lw=1.2, label=law)[0]
            stuck = [(zz, s) for zz, s, r in zip(z, ssi, mine, strict=True) if not r["stick_free"]]
            if stuck:
                ax_ssi.plot(*zip(*stuck, strict=True), "x", ms=9, color=line.get_color())
            ax_err.plot(z, err, marker="o", lw=1.2, label=law)
        ax_ssi.set_yscale("log")
        ax_ssi.set_xlabel("requested bit speed [rad/s]")
        ax_ssi.set_ylabel("stick-slip severity SSI (x: stick-slip)")
        ax_err.set_xlabel("requested bit speed [rad/s]")
        ax_err.set_ylabel("mean bit speed - request [%]")
        ax_err.set_ylim(-30, 10)
        for ax in (ax_ssi, ax_err):
            ax.grid(alpha=0.3)
        ax_err.legend(loc="lower right", fontsize=8)
        fig.suptitle(
            "Head-to-head, engagement at 10 rad/s, last 30 s of 60 s, every law on its "
            "estimate of the well"
        )
        path = out / "compare_ssi_error.png"
        save_figure(fig, path)
        paths.append(path)
    if traces:
        fig, ax = plt.subplots(figsize=(12, 4.5))
        for law, trace in traces.items():
            ax.plot(trace.t, trace.bit_speed, lw=0.9, label=law)
        ax.axhline(TRACE_SETPOINT, color="k", lw=0.6, ls="--")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("bit speed z [rad/s]")
        ax.set_title(f"Bit speed, request {TRACE_SETPOINT:g} rad/s")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        path = out / f"compare_traces_{TRACE_SETPOINT:g}.png"
        save_figure(fig, path)
        paths.append(path)
    return paths


def write_report(
    rows: Sequence[dict[str, Any]], traces: dict[str, Signals], out: Path, header: str
) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    json_path = write_json(rows, out)
    md_path = out / "compare.md"
    md_path.write_text(markdown(rows, header))
    plots = write_plots(rows, traces, out)
    checks = verdict(rows)
    exceptions = dominance(rows)
    return {
        "runs": len(rows),
        "json": str(json_path),
        "markdown": str(md_path),
        "plots": [str(p) for p in plots],
        "product_wins": all(passed(c) for c in checks if c["required"]) if checks else None,
        "product_dominates": not exceptions,
        "exceptions": len(exceptions),
    }
