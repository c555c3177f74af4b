"""``stickslip compare``: our laws against the soft-torque systems rigs already run.

Every controller runs on the same emulator from the same start: the bit engages at
``ENGAGEMENT_SPEED`` (10 rad/s) and the law is asked for each requested bit speed, for
``DURATION_S`` (60 s; a case may run longer); metrics are those of
:mod:`hil.evaluation.metrics` over the last half.

No law is told more than a rig can know.  Each reads its own estimate of the well (the
case says which, :mod:`hil.studies.compare_cases`), and the signals a rig has: every law
runs on the surface signals (``surface`` sensing: the top drive's speed and torque, and
for a law on the bit speed, the surface observer's estimate of it) at
``SURFACE_RATE_HZ``; the laws of ``wired_pipe`` also run on a wired-pipe MWD link
(``mwd`` sensing, 200 Hz), in rows of their own labelled so; the laws of ``wob_assist``
also run with the weight on bit as their second input (``[wob] command`` on a plant with
a drawworks, the WOB read off its hook load as a rig reads it) on the cases of
:data:`WOB_ASSIST_CASES` at the requests up to twice the well's floor (above, the WOB is
left at the driller's), on the runtime engine (the compiled one holds the WOB constant)
for :data:`WOB_ASSIST_DURATION_S`: the WOB comes off the bit first, and the speed
follows.  The compiled engine models the sensing path it is given
(:mod:`hil.engines.sensing`); a process pool runs the jobs side by side.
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

from controller.floor import well_floor
from controller.laws import LAWS
from hil.engines.simulate import EngineOptions, simulate
from hil.evaluation.metrics import TRACKING_KEYS, run_metrics
from hil.evaluation.signals import Signals
from hil.scenarios.scenario import Scenario, engagement
from hil.studies.compare_cases import CASES
from hil.studies.names import CONTROLLERS, DURATION_S, ENGAGEMENT_SPEED, SETPOINTS
from rigkit.well import Well

SURFACE_RATE_HZ = 100.0
MWD_RATE_HZ = 200.0
TRACE_SETPOINT = 5.0
WIRED_PIPE = ("product",)
WOB_ASSIST = ("product",)
WOB_ASSIST_CASES = ("nominal", "wob0.7", "wob1.3")
WOB_ASSIST_DURATION_S = 120.0
WOB_ASSIST_FLOORS = 2.0  # requests up to this many times the told well's floor: above, the
# highest WOB for the request is far above the driller's, and the WOB is left alone
SURFACE, MWD = "surface", "mwd"
ROW_KEYS = (
    "controller",
    "label",
    "sensing",
    "setpoint",
    "case",
    "plant_tau_s",
    "law_tau_s",
    "stick_fraction",
    "ssi",
    "bit_speed_mean",
    "bit_speed_error",
    "peak_surface_torque",
    "settle_s",
    "stuck_s",
    "stick_free",
    "wob_assist",
)
ROBUSTNESS_CASES = tuple(name for name in CASES if name not in ("nominal", "inertia"))


@dataclass(frozen=True)
class Job:
    controller: str
    setpoint: float
    case: str
    sensing: str = SURFACE
    keep_trace: bool = False
    engine: str = "compiled"
    wob_assist: bool = False

    @property
    def label(self) -> str:
        """The row's name: the law, and the link it reads when that is not the surface's,
        or the WOB assist it has."""
        if self.wob_assist:
            return f"{self.controller} (WOB assist)"
        return self.controller if self.sensing == SURFACE else f"{self.controller} (wired pipe)"


def check_names(controllers: Sequence[str], cases: Sequence[str]) -> None:
    for name in controllers:
        if name not in LAWS:
            raise ValueError(
                f"--controllers: unknown law {name!r}; registered: {', '.join(sorted(LAWS))}"
            )
    for name in cases:
        if name not in CASES:
            raise ValueError(f"--cases: unknown case {name!r}; known: {', '.join(CASES)}")


def control_rate_hz(law: str, sensing: str = SURFACE) -> float:
    """A law's control rate in the studies: the wired pipe's 200 Hz for a law on the MWD
    link, the surface signals' 100 Hz otherwise."""
    return MWD_RATE_HZ if sensing == MWD and LAWS[law].reads_bit_speed else SURFACE_RATE_HZ


def job_scenario(well: Well, job: Job) -> Scenario:
    """One job's run: the case's plant, the law told the case's estimate of ``well``."""
    setup = CASES[job.case](well)
    tables = dict(setup.tables)
    tables["law"] = {**tables.get("law", {}), "sensing": job.sensing}
    if job.sensing == SURFACE:
        tables["mwd"] = {"profile": "none"}
    duration = setup.duration_s or DURATION_S
    if job.wob_assist:
        tables.update(drawworks={"enabled": True}, wob={"mode": "command"})
        duration = max(duration, WOB_ASSIST_DURATION_S)
    return engagement(
        ENGAGEMENT_SPEED,
        job.controller,
        setpoint=job.setpoint,
        duration_s=duration,
        well=setup.plant_well,
        law_well=setup.law_well,
        rate_hz=control_rate_hz(job.controller, job.sensing),
        tables=tables,
        name=f"{job.label}@{job.setpoint:g}/{job.case}",
    )


def run_job(well: Well, job: Job) -> tuple[dict[str, Any], Signals | None]:
    scenario = job_scenario(well, job)
    trace = simulate(scenario, EngineOptions(engine=job.engine))
    return row_of(job, scenario, trace), trace if job.keep_trace else None


def row_of(job: Job, scenario: Scenario, trace: Signals) -> dict[str, Any]:
    metrics = run_metrics(
        trace.t, trace.bit_speed, trace.axial_y, trace.surface_torque, job.setpoint
    )
    row: dict[str, Any] = {
        "controller": job.controller,
        "label": job.label,
        "sensing": job.sensing,
        "setpoint": job.setpoint,
        "case": job.case,
        "wob_assist": job.wob_assist,
        "plant_tau_s": scenario.well.constants().tau,
        "law_tau_s": scenario.law().context.delay,
    }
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
    wired_pipe: Sequence[str] = WIRED_PIPE,
    wob_assist: Sequence[str] = WOB_ASSIST,
) -> tuple[list[dict[str, Any]], dict[str, Signals]]:
    """Every controller x setpoint x case on surface sensing, then the ``wired_pipe``
    laws (among ``controllers``) on the MWD link, then the ``wob_assist`` laws with the
    WOB as their second input (on the cases of :data:`WOB_ASSIST_CASES`); rows in that
    order, and the nominal traces at :data:`TRACE_SETPOINT` by label (when that setpoint
    is asked for). ``engine`` ``runtime`` runs the controller's own runtime and its
    links (about 2 s a run). Every case's scenario is built, and so checked, before
    anything runs."""
    check_names(controllers, cases)
    check_names(wired_pipe, ())
    check_names(wob_assist, ())
    for z in setpoints:
        if not (math.isfinite(z) and z > 0.0):
            raise ValueError(f"--setpoints: a requested bit speed must be > 0, got {z!r}")
    runs = [(c, SURFACE) for c in controllers]
    runs += [(c, MWD) for c in wired_pipe if c in controllers and LAWS[c].reads_bit_speed]
    jobs = [
        Job(c, z, k, sensing, keep_trace=(k == "nominal" and z == TRACE_SETPOINT), engine=engine)
        for c, sensing in runs
        for z in setpoints
        for k in cases
    ]
    near = WOB_ASSIST_FLOORS * well_floor(well)
    jobs += [
        Job(c, z, k, engine="runtime", wob_assist=True)
        for c in wob_assist
        if c in controllers
        for z in setpoints
        if z <= near
        for k in cases
        if k in WOB_ASSIST_CASES
    ]
    for job in {(j.label, j.case): j for j in jobs}.values():
        try:  # a tuning the well refuses, an estimate too far off: before any run
            job_scenario(well, job).law()
        except ValueError as exc:
            raise ValueError(f"case {job.case}, {job.label}: {exc}") from None
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    results: dict[Job, tuple[dict[str, Any], Signals | None]] = {}
    started = time.monotonic()
    say = progress or (lambda line: None)
    if workers <= 1:
        for i, job in enumerate(jobs, 1):
            results[job] = run_job(well, job)
            say(_progress_line(i, len(jobs), job, started))
    else:
        # one batch per controller: a worker compiles each law it runs once (about 0.5 s);
        # a run on the runtime engine compiles nothing, and goes alone
        compiled = [j for j in jobs if j.engine == "compiled"]
        batches = [[j for j in compiled if j.controller == c] for c in dict.fromkeys(controllers)]
        batches = [b for b in batches if b] + [[j] for j in jobs if j.engine != "compiled"]
        done = 0
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_run_jobs_in_worker, well, b): b for b in batches}
            for future in as_completed(futures):
                for job, result in zip(futures[future], future.result(), strict=True):
                    done += 1
                    results[job] = result
                    say(_progress_line(done, len(jobs), job, started))
    rows = [results[job][0] for job in jobs]
    traces = {job.label: trace for job in jobs if (trace := results[job][1]) is not None}
    return rows, traces


def _progress_line(done: int, total: int, job: Job, started: float) -> str:
    return (
        f"compare: {done}/{total} {job.label} at {job.setpoint:g} rad/s, {job.case} "
        f"({time.monotonic() - started:.1f} s)"
    )


def print_progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
