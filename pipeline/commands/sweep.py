"""Parametric study of the initial angle of attack or the initial pitch rate.

The paper's two studies at 20 m/s and a 60 deg slope: initial angle of attack
in 0, +-5, +-10, +-20 deg with no initial pitch rate (its Figs. 16-19), and
initial pitch rate in 0, +-10, +-30, +-45 deg/s with no angle of attack
(Figs. 20-23). All cases are integrated in one call.
Angles follow the project's slope convention (docs/studies.md).

Writes into --out: one CSV per case (cases/<name>.csv), summary.csv
(overturned or not, when, which way, final slope, depth, horizontal travel),
the figures (trajectory.png, slope.png, alpha.png, omega.png), index.html
(one self-contained page), report.pdf and provenance.json.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
from pathlib import Path

from pipeline import studies
from pipeline.adapter import run_body
from pipeline.config import load_run
from pipeline.errors import InputError
from pipeline.commands.tasks import add_task_options, check_workers, task_client


def float_list(text: str, option: str) -> list[float]:
    """Parse ``"0,5,-5"`` into floats; an :class:`InputError` names the option."""
    items = [s.strip() for s in str(text).split(",")]
    if not items or any(s == "" for s in items):
        raise InputError(f"{option}: expected a comma-separated list of numbers, got {text!r}")
    out = []
    for s in items:
        try:
            v = float(s)
        except ValueError:
            raise InputError(f"{option}: {s!r} is not a number") from None
        if not math.isfinite(v):
            raise InputError(f"{option}: {s!r} is not a finite number")
        out.append(v)
    if len(set(out)) != len(out):
        raise InputError(f"{option}: values repeat in {text!r}")
    return out


def check_out_dir(text: str) -> None:
    """``--out`` must be a folder or not exist yet (it is created on success only)."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise InputError(f"{text}: --out exists and is not a folder")
    for parent in p.parents:
        if parent.exists() and not parent.is_dir():
            raise InputError(f"{text}: --out lies under {parent}, which is not a folder")


def allow_negative_lists(parser: argparse.ArgumentParser) -> None:
    """Let option values such as ``-10,-5,0`` through (argparse sees a flag otherwise)."""
    parser._negative_number_matcher = re.compile(r"^-\.?\d[\d.,eE+-]*$")


def add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--speed", type=float, required=True, help="entry speed of the CG [m/s]")
    parser.add_argument("--slope", type=float, required=True,
                        help="slope angle at entry [deg below the horizontal, nose-down +]")
    parser.add_argument("--run", default=None,
                        help="run folder (or run.toml) whose [vehicle], [water] and [simulation] "
                             "to use; default: the experiment vehicle (65.1 kg, CG 1.08 m from "
                             "the tail, J 33.56 kg m^2, L 2 m) in fresh water")
    parser.add_argument("--dt", type=float, default=None,
                        help="integration step [s] (default: the run's, else 1e-4 for sweep "
                             "and 1e-3 for optimize)")
    parser.add_argument("--wetted", choices=("geometric", "axial"), default=None,
                        help="wetted-length model (default: the run's, else geometric)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def setup_from_args(args, default_dt_s: float = 1e-4) -> studies.StudySetup:
    """The :class:`~pipeline.studies.StudySetup` of a ``sweep``/``optimize`` command line."""
    if not (math.isfinite(args.speed) and args.speed > 0):
        raise InputError(f"--speed: the entry speed must be > 0 m/s, got {args.speed}")
    if not (math.isfinite(args.slope) and 0 < args.slope < 180):
        raise InputError(f"--slope: the slope angle must be in (0, 180) deg, got {args.slope}")
    if args.dt is not None and not (math.isfinite(args.dt) and 0 < args.dt <= 0.01):
        raise InputError(f"--dt: the step must be in (0, 0.01] s, got {args.dt}")
    cfg = body = None
    if args.run:
        p = Path(args.run)
        cfg = load_run(p / "run.toml" if p.is_dir() else p)
        body = run_body(cfg)
    return studies.make_setup(args.speed, args.slope, run=cfg, body=body, dt_s=args.dt,
                              wetted=args.wetted, default_dt_s=default_dt_s)


def check_alphas(values: list[float], option: str = "--alpha") -> None:
    if any(abs(a) >= 90 for a in values):
        raise InputError(f"{option}: angles of attack must be within (-90, 90) deg, got {values}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    allow_negative_lists(parser)
    add_common(parser)
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--alpha", help="initial angles of attack [deg], e.g. 0,5,-5,10,-10,20,-20 "
                                       "(initial pitch rate --omega0)")
    which.add_argument("--omega", help="initial pitch rates [deg/s], e.g. 0,10,-10,30,-30,45,-45 "
                                       "(initial angle of attack --alpha0)")
    parser.add_argument("--alpha0", type=float, default=0.0,
                        help="initial angle of attack of an --omega study [deg] (default 0)")
    parser.add_argument("--omega0", type=float, default=0.0,
                        help="initial pitch rate of an --alpha study [deg/s] (default 0)")
    parser.add_argument("--t-end", dest="t_end", type=float, default=0.2,
                        help="simulated time after the nose touches the water [s] (default 0.2)")
    add_task_options(parser, "split the cases into Dask tasks on this many local worker "
                             "processes (default: all in this process; the same values)",
                     "split the cases into tasks on an existing Dask scheduler")


def run(args) -> int:
    check_out_dir(args.out)
    if args.alpha is not None:
        values = float_list(args.alpha, "--alpha")
        kind = "alpha"
        check_alphas(values)
    else:
        values = float_list(args.omega, "--omega")
        kind = "omega"
        check_alphas([args.alpha0], "--alpha0")
    if not (math.isfinite(args.t_end) and 0 < args.t_end <= 5.0):
        raise InputError(f"--t-end: must be in (0, 5] s, got {args.t_end}")
    setup = setup_from_args(args)
    check_workers(args)
    with contextlib.ExitStack() as stack:
        client = task_client(stack, args)
        result = studies.run_sweep(setup, kind=kind, values=values, alpha0_deg=args.alpha0,
                                   omega0_degs=args.omega0, t_end_s=args.t_end, client=client)
    studies.write_sweep(args.out, result)
    if not args.quiet:
        print(studies.sweep_text(result))
    return 0
