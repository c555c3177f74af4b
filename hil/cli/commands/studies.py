"""``stickslip map | montecarlo``: the resumable studies (locally or on a Dask cluster)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from hil.cli.args import add_study_flags, finite_float, tuning_flags, workers_flag
from hil.cli.output import write_json
from hil.cli.registry import Command
from hil.engines.names import CONTROLLER_CHOICES, OPEN_LOOP
from hil.units import UNITS

if TYPE_CHECKING:
    from rigkit.well import Well


def study_tuning(args: argparse.Namespace) -> dict[str, Any]:
    """``--tune``, checked against the law's tuning before any cell runs."""
    tuning = tuning_flags(args)
    if tuning and args.controller == OPEN_LOOP:
        raise ValueError("--tune: the open loop 'none' has no tuning")
    if tuning:
        from hil.scenarios.scenario import engagement

        engagement(10.0, args.controller, tuning=tuning, well=_load_well(args.well))
    return tuning


def map_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--controller",
        choices=CONTROLLER_CHOICES,
        metavar="LAW",
        default="product",
        help="a registered law or 'none': %(choices)s",
    )
    p.add_argument(
        "--omega0",
        default=None,
        metavar="A:B:N",
        help="surface speed axis, in the --units speed unit (default: 2:20:40 rad/s)",
    )
    p.add_argument(
        "--wob",
        default=None,
        metavar="A:B:N",
        help="weight-on-bit axis, in the --units force unit (default: 0.5-1.5 x the well's, 40)",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=A:B:N",
        help="one more axis: a well field (SI, e.g. length_m) or disturbance (repeatable)",
    )
    p.add_argument("--duration", type=finite_float, default=30.0, help="seconds per cell")
    add_study_flags(p)


def run_map(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.stick_slip_map import MapSpec
    from hil.studies.study_commands import map_axes, run_map_command

    units = UNITS[args.units]
    spec = MapSpec(
        controller=args.controller,
        axes=map_axes(well, args.omega0, args.wob, args.param, units),
        duration_s=args.duration,
        tuning=study_tuning(args),
        seed=args.seed,
    )
    well_path = str(args.well or "the paper's table")
    write_json(
        run_map_command(well, well_path, spec, args.out, units, workers_flag(args), args.scheduler),
        None,
    )


def montecarlo_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--controller",
        choices=CONTROLLER_CHOICES,
        metavar="LAW",
        default="product",
        help="a registered law or 'none': %(choices)s",
    )
    p.add_argument(
        "--omega0", type=finite_float, default=10.0, help="engagement speed (--units speed unit)"
    )
    p.add_argument(
        "--setpoint",
        type=finite_float,
        default=None,
        help="requested bit speed (--units speed unit; default: --omega0)",
    )
    p.add_argument("--samples", type=int, default=200, help="number of samples")
    p.add_argument(
        "--uncertainty",
        action="append",
        default=[],
        metavar="KEY=REL",
        help="relative bound of one well field, e.g. mu_static=0.2 or mu_static=20%% "
        "(repeatable; default: mu_static, mu_coulomb, weight_on_bit_n at 20 %%)",
    )
    p.add_argument("--duration", type=finite_float, default=30.0, help="seconds per sample")
    add_study_flags(p)


def run_montecarlo(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.montecarlo import DEFAULT_UNCERTAINTY, MonteCarloSpec, parse_uncertainty
    from hil.studies.study_commands import run_montecarlo_command

    units = UNITS[args.units]
    uncertainty = dict(parse_uncertainty(text) for text in args.uncertainty)
    spec = MonteCarloSpec(
        controller=args.controller,
        omega0=units.si("speed", args.omega0),
        setpoint=None if args.setpoint is None else units.si("speed", args.setpoint),
        samples=args.samples,
        uncertainty=uncertainty or dict(DEFAULT_UNCERTAINTY),
        duration_s=args.duration,
        seed=args.seed,
        tuning=study_tuning(args),
    )
    well_path = str(args.well or "the paper's table")
    write_json(
        run_montecarlo_command(well, well_path, spec, args.out, workers_flag(args), args.scheduler),
        None,
    )


MAP = Command(
    "map",
    "stick-slip map: a grid of runs over surface speed x WOB (x any parameter)",
    map_arguments,
    run_map,
    description="Each cell engages at omega0 and requests omega0 at the bit, on the well "
    "with the cell's WOB and parameters (the law tuned on the given well); metrics over the "
    "last half: map.json, map.parquet and heat maps.  Resumable: run again into the same "
    "--out to finish a study.",
)
MONTECARLO = Command(
    "montecarlo",
    "probability of stick-slip under parameter uncertainty",
    montecarlo_arguments,
    run_montecarlo,
    description="Samples draw each uncertain well parameter uniformly within +-its bound "
    "(default: mu_static, mu_coulomb and weight_on_bit_n +-20 %); each runs like a map "
    "cell.  montecarlo.json: the probability with a 95 % Wilson interval, and every sample.",
)


def _load_well(path: object) -> Well:
    from rigkit.well import load_well

    return load_well(path)  # type: ignore[arg-type]
