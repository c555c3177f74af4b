"""``stickslip compare``: our laws against the soft-torque systems rigs already run.

Every controller runs on the same emulator from the same start: the bit engages at
``ENGAGEMENT_SPEED`` (10 rad/s) and the law is asked for each requested bit speed, for
``DURATION_S`` (60 s); metrics are those of :mod:`hil.evaluation.metrics` over the last half.
Laws on surface signals alone (``reads_bit_speed`` False: the baselines) sample them every
``SURFACE_PERIOD_S`` (10 ms); laws on the bit speed run at ``MWD_RATE_HZ`` (200 Hz).  The
compiled engine (:mod:`hil.engines.fast_loop`) runs each case; a process pool runs them
side by side.

Robustness cases (:data:`CASES`) change the plant, never the law's tuning, which stays
on the nominal well: ``wob0.7``/``wob1.3`` scale the weight on bit, ``len0.9``/``len1.1``
the string length (so the law's tau is off too), ``tauhat0.9``/``tauhat1.1`` the law's
delay estimate, ``dist_paper`` adds the paper's disturbance (|omega| <= 0.894 rad/s^2),
``dist_big`` ten times that, and ``inertia`` replaces the velocity source by a top drive
with inertia and its own speed loop (:class:`plant_emulator.top_drive.TopDriveSettings`).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

from controller.laws import LAWS
from hil.engines.simulate import EngineOptions, simulate
from hil.evaluation.metrics import TRACKING_KEYS, run_metrics
from hil.evaluation.signals import Signals
from hil.scenarios.scenario import Scenario, engagement
from hil.studies.names import CONTROLLERS, DURATION_S, ENGAGEMENT_SPEED, SETPOINTS
from rigkit.well import Well

SURFACE_PERIOD_S = 0.01
MWD_RATE_HZ = 200.0
PAPER_DISTURBANCE = 0.894  # rad/s^2, the bound of the paper's figures
TRACE_SETPOINT = 5.0
ROW_KEYS = (
    "controller",
    "setpoint",
    "case",
    "stick_fraction",
    "ssi",
    "bit_speed_mean",
    "bit_speed_error",
    "peak_surface_torque",
    "settle_s",
    "stuck_s",
    "stick_free",
)


Change = Callable[[Well], tuple[Well, dict[str, Any]]]


def _scaled(field_name: str, factor: float) -> Change:
    """The plant's well with one field scaled; the law keeps the nominal well."""

    def change(well: Well) -> tuple[Well, dict[str, Any]]:
        return well.with_changes(**{field_name: getattr(well, field_name) * factor}), {}

    return change


def _tau_estimate(factor: float) -> Change:
    def change(well: Well) -> tuple[Well, dict[str, Any]]:
        return well, {"law": {"tau": factor * well.constants().tau}}

    return change


def _disturbed(bound: float) -> Change:
    def change(well: Well) -> tuple[Well, dict[str, Any]]:
        return well, {"scenario": {"disturbance": bound}}

    return change


def _inertia(well: Well) -> tuple[Well, dict[str, Any]]:
    return well, {"top_drive": {"inertia_kg_m2": 2900.0}}


CASES: dict[str, Change] = {
    "nominal": lambda well: (well, {}),
    "wob0.7": _scaled("weight_on_bit_n", 0.7),
    "wob1.3": _scaled("weight_on_bit_n", 1.3),
    "len0.9": _scaled("length_m", 0.9),
    "len1.1": _scaled("length_m", 1.1),
    "tauhat0.9": _tau_estimate(0.9),
    "tauhat1.1": _tau_estimate(1.1),
    "dist_paper": _disturbed(PAPER_DISTURBANCE),
    "dist_big": _disturbed(10.0 * PAPER_DISTURBANCE),
    "inertia": _inertia,
}
ROBUSTNESS_CASES = tuple(name for name in CASES if name not in ("nominal", "inertia"))


@dataclass(frozen=True)
class Job:
    controller: str
    setpoint: float
    case: str
    keep_trace: bool = False
    engine: str = "compiled"


def check_names(controllers: Sequence[str], cases: Sequence[str]) -> None:
    for name in controllers:
        if name not in LAWS:
            raise ValueError(
                f"--controllers: unknown law {name!r}; registered: {', '.join(sorted(LAWS))}"
            )
    for name in cases:
        if name not in CASES:
            raise ValueError(f"--cases: unknown case {name!r}; known: {', '.join(CASES)}")


def control_rate_hz(law: str) -> float:
    """A law's control rate in the studies: the MWD's 200 Hz for a law on the bit speed,
    the surface signals' 100 Hz for one on surface signals alone."""
    return MWD_RATE_HZ if LAWS[law].reads_bit_speed else 1.0 / SURFACE_PERIOD_S


def job_scenario(well: Well, job: Job) -> Scenario:
    """One job's run: the case's plant, the law told the nominal ``well``."""
    plant_well, tables = CASES[job.case](well)
    return engagement(
        ENGAGEMENT_SPEED,
        job.controller,
        setpoint=job.setpoint,
        duration_s=DURATION_S,
        well=plant_well,
        law_well=well,
        rate_hz=control_rate_hz(job.controller),
        tables=tables,
        name=f"{job.controller}@{job.setpoint:g}/{job.case}",
    )


def run_job(well: Well, job: Job) -> tuple[dict[str, Any], Signals | None]:
    trace = simulate(job_scenario(well, job), EngineOptions(engine=job.engine))
    return row_of(job, trace), trace if job.keep_trace else None


def row_of(job: Job, trace: Signals) -> dict[str, Any]:
    metrics = run_metrics(
        trace.t, trace.bit_speed, trace.axial_y, trace.surface_torque, job.setpoint
    )
    row: dict[str, Any] = {"controller": job.controller, "setpoint": job.setpoint, "case": job.case}
    for key in ("stick_fraction", "ssi", "bit_speed_mean", *TRACKING_KEYS):
        row[key] = metrics[key]
    row["stick_free"] = metrics["stick_fraction"] == 0.0
    return row


def _run_jobs_in_worker(well: Well, jobs: list[Job]) -> list[tuple[dict[str, Any], Signals | None]]:
    return [run_job(well, job) for job in jobs]


def run_compare(
    well: Well,
    controllers: Sequence[str] = CONTROLLERS,
    setpoints: Sequence[float] = SETPOINTS,
    cases: Sequence[str] = ("nominal",),
    workers: int | None = None,
    progress: Callable[[str], None] | None = None,
    engine: str = "compiled",
) -> tuple[list[dict[str, Any]], dict[str, Signals]]:
    """Every controller x setpoint x case; rows in that order, and the nominal traces at
    :data:`TRACE_SETPOINT` by controller (when that setpoint is asked for).  ``engine``
    ``runtime`` runs the controller's own runtime and MWD link (about 2 s a run)."""
    check_names(controllers, cases)
    for z in setpoints:
        if not (math.isfinite(z) and z > 0.0):
            raise ValueError(f"--setpoints: a requested bit speed must be > 0, got {z!r}")
    for name in controllers:  # a tuning rule undefined for this well fails before any run
        job_scenario(well, Job(name, setpoints[0], "nominal"))
    jobs = [
        Job(c, z, k, keep_trace=(k == "nominal" and z == TRACE_SETPOINT), engine=engine)
        for c in controllers
        for z in setpoints
        for k in cases
    ]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    results: dict[Job, tuple[dict[str, Any], Signals | None]] = {}
    started = time.monotonic()
    say = progress or (lambda line: None)
    if workers <= 1:
        for i, job in enumerate(jobs, 1):
            results[job] = run_job(well, job)
            say(_progress_line(i, len(jobs), job, started))
    else:
        # one batch per controller: a worker compiles each law it runs once (about 0.5 s)
        batches = [[j for j in jobs if j.controller == c] for c in dict.fromkeys(controllers)]
        done = 0
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_run_jobs_in_worker, well, b): b for b in batches}
            for future in as_completed(futures):
                for job, result in zip(futures[future], future.result(), strict=True):
                    done += 1
                    results[job] = result
                    say(_progress_line(done, len(jobs), job, started))
    rows = [results[job][0] for job in jobs]
    traces = {job.controller: trace for job in jobs if (trace := results[job][1]) is not None}
    return rows, traces


def _progress_line(done: int, total: int, job: Job, started: float) -> str:
    return (
        f"compare: {done}/{total} {job.controller} at {job.setpoint:g} rad/s, {job.case} "
        f"({time.monotonic() - started:.1f} s)"
    )


def print_progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
