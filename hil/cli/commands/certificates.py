"""``stickslip verify | synthesize | envelope | analyze``: certificates of Theorem 2."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.args import EXIT_CHECK_FAILED, add_certificate_run, add_well, finite_float, output_file
from hil.cli.output import write_json
from hil.cli.registry import Command

if TYPE_CHECKING:
    from rigkit.well import Well


def verify_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("certificate", type=Path, help="a certificate JSON")
    p.add_argument("--mu", type=finite_float, default=None, help="evaluate t*(mu, phi) of (14)")
    p.add_argument(
        "--phi-norm", type=finite_float, default=None, help="norm of the initial function in (14)"
    )
    add_well(p)


def verify(args: argparse.Namespace, well: Well) -> int:
    from hil.certify import commands as certify

    report = certify.run_verify(
        certify.load_certificate(args.certificate, well), args.mu, args.phi_norm
    )
    write_json(report, None)
    failed = str(report.get("verdict", "")).startswith("not a certificate")
    return EXIT_CHECK_FAILED if failed else 0


def synthesize_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--sigma", type=finite_float, required=True, help="decay rate sigma > 0 of Theorem 2"
    )
    p.add_argument(
        "--omega-bound",
        type=finite_float,
        default=0.8,
        help="bound on the disturbance omega of (3) [rad/s^2]",
    )
    p.add_argument(
        "--objective",
        choices=("bound", "sigma"),
        default="bound",
        help="minimise the bound (13) or maximise sigma",
    )
    p.add_argument(
        "--strongly-stable",
        action="store_true",
        help="keep |d| + |b K0| < 1: robust to delay mismatch (objective bound)",
    )
    p.add_argument(
        "--gains",
        type=finite_float,
        nargs=2,
        metavar=("K0", "K1"),
        default=None,
        help="certify these gains instead of searching",
    )
    p.add_argument("--out", type=output_file, required=True, help="certificate JSON")
    add_well(p)


def synthesize(args: argparse.Namespace, well: Well) -> None:
    from hil.certify import commands as certify

    if args.omega_bound <= 0.0 or args.sigma <= 0.0:
        raise ValueError("--sigma and --omega-bound must be > 0")
    gains = None if args.gains is None else (args.gains[0], args.gains[1])
    write_json(
        certify.run_synthesize(
            well,
            args.sigma,
            args.omega_bound,
            args.objective,
            args.out,
            args.strongly_stable,
            gains,
        ),
        None,
    )


def envelope_arguments(p: argparse.ArgumentParser) -> None:
    add_certificate_run(p)
    p.add_argument("--trials", type=int, default=20, help="disturbed runs")
    p.add_argument("--duration", type=finite_float, default=12.0, help="seconds per run")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run's disturbance")
    add_well(p)


def envelope(args: argparse.Namespace, well: Well) -> None:
    from hil.certify import commands as certify

    if args.trials < 1:
        raise ValueError(f"--trials must be >= 1, got {args.trials}")
    cert = certify.load_certificate(args.certificate, well)
    write_json(
        certify.run_envelope(well, cert, args.omega0, args.trials, args.duration, args.seed), None
    )


def analyze_arguments(p: argparse.ArgumentParser) -> None:
    add_certificate_run(p)
    p.add_argument("--derivative-filter", type=finite_float, default=0.05, help="T_f [s]")
    add_well(p)


def analyze(args: argparse.Namespace, well: Well) -> None:
    from hil.certify import commands as certify

    cert = certify.load_certificate(args.certificate, well)
    write_json(certify.run_analyze(well, cert, args.omega0, args.derivative_filter), None)


VERIFY = Command("verify", "check a certificate of Theorem 2 in float64", verify_arguments, verify)
SYNTHESIZE = Command(
    "synthesize",
    "design gains and a certificate (cvxpy, Clarabel)",
    synthesize_arguments,
    synthesize,
)
ENVELOPE = Command(
    "envelope", "check the certified envelope (13) in simulation", envelope_arguments, envelope
)
ANALYZE = Command("analyze", "spectrum of the linearised closed loop", analyze_arguments, analyze)
