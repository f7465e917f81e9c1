"""Estimate named model coefficients from the measured under-water tracks of runs.

Each run's stages up to its under-water track and entry state run as a Dask
task (its own cache under ROOT/data/processed/<run>/); the coefficients of
--params are then fitted by weighted least squares against every run's
track (slope and CG displacements at the track times), each evaluation one
batch of simulations per run on the cluster: a LocalCluster of --workers
worker processes (default: the usable cores) or an existing scheduler
(--scheduler). Writes OUT/fit.json (per coefficient: value, std, ci95,
identifiable) and OUT/fit.html, fit.pdf. `validate` uses the values with
`[model] coefficients = "PATH/fit.json"` in a run.toml.

`waterentry fit --list` prints the named coefficients of the model, one per
line: NAME DEFAULT UNIT description (docs/model.md, Named coefficients).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pipeline.commands.tasks import (add_task_options, check_run_names, check_workers,
                                     cluster_description)
from pipeline.errors import InputError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dirs", nargs="*", metavar="RUN_DIR", help="run folders (run.toml)")
    p.add_argument("--list", action="store_true",
                   help="print the named coefficients (NAME DEFAULT UNIT description) and exit")
    p.add_argument("--params", default=None, metavar="NAME,...",
                   help="the coefficients to estimate (see --list)")
    p.add_argument("--out", type=Path, default=None, help="output folder (fit.json, fit.html, fit.pdf)")
    p.add_argument("--holdout", choices=("loo", "none"), default="loo",
                   help="loo (default): also the leave-one-run-out prediction error of each run")
    p.add_argument("--bootstrap", type=int, default=None, metavar="N",
                   help="bootstrap resamples of the runs (default 100; 0: off)")
    p.add_argument("--seed", type=int, default=None, help="bootstrap seed")
    add_task_options(p, "local worker processes (default: the usable cores)",
                     "an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--root", type=Path, default=None,
                   help="folder holding data/processed/ (default: current directory)")
    p.add_argument("--quiet", action="store_true", help="no summary on stdout")


def run(args) -> int:
    from pipeline.model.named import list_lines, parse_names

    if args.list:
        print("\n".join(list_lines()))
        return 0
    if not args.run_dirs:
        raise InputError("give at least one RUN_DIR (or --list)")
    if args.params is None or args.out is None:
        raise InputError("--params NAME,... and --out DIR are required (see --list)")
    try:
        names = parse_names(args.params)
    except ValueError as exc:
        raise InputError(f"--params: {exc}") from None
    check_workers(args)
    from pipeline.stages.fit import DEFAULT_BOOTSTRAP, DEFAULT_BOOTSTRAP_SEED

    n_boot = DEFAULT_BOOTSTRAP if args.bootstrap is None else args.bootstrap
    if n_boot < 0 or n_boot == 1:
        raise InputError(f"--bootstrap must be 0 (off) or at least 2, got {n_boot}")
    seed = DEFAULT_BOOTSTRAP_SEED if args.seed is None else args.seed
    check_run_names(args.run_dirs)
    root = (args.root or Path.cwd()).resolve()
    from pipeline.parallel import open_client
    from pipeline.stages.fit import check_names, check_run, gather_runs, run_fit

    for d in args.run_dirs:
        check_run(d)

    with open_client(args.workers, args.scheduler) as client:
        how = cluster_description(args, client)
        runs = gather_runs(client, args.run_dirs, root)
        check_names(runs, names)
        doc = run_fit(client, runs, names, args.holdout, n_boot, seed)
    doc["cluster"] = how
    from pipeline.ioutil import write_text
    from pipeline.report.fit import write_fit_report

    args.out.mkdir(parents=True, exist_ok=True)
    write_text(args.out / "fit.json", json.dumps(doc, indent=1) + "\n")
    html, pdf = write_fit_report(doc, args.out)
    if not args.quiet:
        for name, c in doc["coefficients"].items():
            if c["identifiable"]:
                print(f"  {name:<18s} {c['value']:.5g} +- {c['std']:.2g}  95 % "
                      f"[{c['ci95'][0]:.5g}, {c['ci95'][1]:.5g}]  (default {c['default']:.4g})")
            else:
                print(f"  {name:<18s} not identifiable: {c['reason']}")
        for r in doc["runs"]:
            line = (f"  {r['run']}: slope RMS {r['before']['slope_rms_deg']:.3f} -> "
                    f"{r['after']['slope_rms_deg']:.3f} deg")
            if "loo" in r:
                line += f" (held out {r['loo']['slope_rms_deg']:.3f})"
            print(line)
        print(f"fit: {len(doc['runs'])} runs; {args.out / 'fit.json'}; report: {html}  {pdf}")
    return 0
