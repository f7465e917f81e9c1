"""Optimal initial pitch rate for zero angle of attack after entry (Eq. 26, Table 2).

For each initial angle of attack, searches the initial pitch rate on
[-pi/T, pi/T] that minimises the objective (default: |alpha| at full
immersion) with the paper's golden-section search to --tol rad/s (Step 2
erratum fixed), cross-checked with scipy's bounded Brent search. All entry
cases advance in lockstep, one simulation call per iteration. A grid of the
objective checks unimodality (warning when it fails). Angles follow the
project's slope convention; the paper's Table 2, which uses the opposite
signs, is mapped into it for comparison (docs/studies.md).

Writes into --out: table2.csv, objective_grid.csv, one CSV per optimal case
(cases/<name>.csv), summary.csv, the figures (trajectory.png, slope.png,
alpha.png, omega.png, objective.png), index.html, report.pdf and
provenance.json.
"""

from __future__ import annotations

import argparse
import contextlib

from pipeline import studies
from pipeline.commands.sweep import (add_common, allow_negative_lists, check_alphas, check_out_dir,
                                     float_list, setup_from_args)
from pipeline.errors import InputError
from pipeline.commands.tasks import add_task_options, check_workers, task_client


def add_arguments(parser: argparse.ArgumentParser) -> None:
    allow_negative_lists(parser)
    add_common(parser)
    parser.add_argument("--alpha", required=True,
                        help="initial angles of attack [deg], e.g. -10,-5,0,5,10")
    parser.add_argument("--T", dest="T", type=float, default=0.2,
                        help="horizon T of Eq. 26 [s]: bounds |omega0| < pi/T and ends each "
                             "run (default 0.2)")
    parser.add_argument("--objective", choices=("immersion", "T"), default="immersion",
                        help="|alpha| at full immersion (default; reproduces Table 2) or at T")
    parser.add_argument("--tol", type=float, default=1e-4,
                        help="golden-section accuracy W [rad/s] (default 1e-4, the paper's)")
    parser.add_argument("--grid", type=int, default=41,
                        help="points of the unimodality grid on [-pi/T, pi/T] (default 41; "
                             "0 to skip)")
    parser.add_argument("--no-brent", dest="brent", action="store_false",
                        help="skip the Brent cross-check")
    add_task_options(parser, "processes sharing the evaluations (default: the usable cores, "
                             "at most 2; results do not depend on it)",
                     "share each round's evaluations as tasks of an existing Dask scheduler "
                     "instead")


def run(args) -> int:
    check_out_dir(args.out)
    alphas = float_list(args.alpha, "--alpha")
    check_alphas(alphas)
    if not (args.T > 0):
        raise InputError(f"--T: the horizon must be > 0 s, got {args.T}")
    if not (args.tol > 0):
        raise InputError(f"--tol: the accuracy must be > 0 rad/s, got {args.tol}")
    check_workers(args)
    if args.grid != 0 and args.grid < 3:
        raise InputError(f"--grid: needs at least 3 points (or 0 to skip), got {args.grid}")
    setup = setup_from_args(args, default_dt_s=studies.OPTIMIZE_DT_S)
    with contextlib.ExitStack() as stack:
        client = task_client(stack, args, workers=False)
        result = studies.run_optimize(setup, alphas_deg=alphas, T_s=args.T,
                                      objective=args.objective, tol_rads=args.tol,
                                      grid=args.grid, brent=args.brent,
                                      progress=not args.quiet, workers=args.workers,
                                      client=client)
    studies.write_optimize(args.out, result)
    if not args.quiet:
        print(studies.optimize_text(result))
    return 0
