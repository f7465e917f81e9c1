"""Validate many runs as Dask tasks and write one report across them.

Every run's validate stages run as Dask tasks (each camera's tracking a task of
its own, then the rest of the run on their outcomes): on a LocalCluster of --workers
worker processes (default: the usable cores), or on an existing Dask
scheduler (--scheduler tcp://HOST:PORT; the run folders and ROOT must then be
on storage the workers share). Each run keeps its own cache under
ROOT/data/processed/<run>/, so a rerun with nothing changed does no work. A
failing run does not stop the others: the campaign report lists it with its
one-line error. Writes OUT/campaign.json, campaign.html and campaign.pdf.

Exit status: 0 when every run was validated (whatever the verdicts); 4 when
some runs failed; 2 on bad input (an unreachable scheduler included).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pipeline.campaign import campaign_summary, run_campaign, write_campaign_report
from pipeline.parallel import open_client
from pipeline.commands.tasks import (add_task_options, check_run_names, check_workers,
                                     cluster_description)
from pipeline.errors import InputError
from pipeline.ioutil import write_text
from pipeline.stages import DEFAULT_MC, DEFAULT_SEED

EXIT_SOME_FAILED = 4


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run folders (run.toml)")
    p.add_argument("--out", required=True, type=Path, help="campaign output folder")
    add_task_options(p, "local worker processes (default: the usable cores)",
                     "an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--root", type=Path, default=None,
                   help="folder holding data/processed/ and reports/ (default: current directory)")
    p.add_argument("--mc", type=int, default=DEFAULT_MC,
                   help=f"Monte Carlo simulations per run (default {DEFAULT_MC}; 0: off)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="Monte Carlo seed")
    p.add_argument("--force", action="store_true", help="rerun every stage of every run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    if args.mc < 0 or args.mc == 1:
        raise InputError(f"--mc must be 0 (off) or at least 2, got {args.mc}")
    check_workers(args)
    check_run_names(args.run_dirs)
    root = (args.root or Path.cwd()).resolve()
    with open_client(args.workers, args.scheduler) as client:
        how = cluster_description(args, client)
        outcomes = run_campaign(client, args.run_dirs, root, args.mc, args.seed, args.force,
                                quiet=args.quiet)
        summary = campaign_summary(outcomes, how)
        args.out.mkdir(parents=True, exist_ok=True)
        write_text(args.out / "campaign.json", json.dumps(summary, indent=1) + "\n")
        html, pdf = write_campaign_report(summary, args.out, client)
    for o in outcomes:
        if o["error"]:
            print(f"  ERROR  {o['run']}: {o['error']}")
        else:
            v = "pass" if o["passed"] else f"FAIL ({o['n_failed']} of {o['n_checks']} checks)"
            print(f"  {v:<24s} {o['run']}  (stages run: {', '.join(o['ran']) or 'none'})")
    print(f"campaign: {summary['n_runs']} runs, {summary['n_failed']} failed; report: {html}  {pdf}")
    if summary["n_failed"]:
        print(f"waterentry campaign: {summary['n_failed']} of {summary['n_runs']} runs failed",
              file=sys.stderr)
        return EXIT_SOME_FAILED
    return 0
