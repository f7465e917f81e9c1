"""The command-line options of work split into Dask tasks (``--workers`` / ``--scheduler``)."""

from __future__ import annotations

import argparse
import contextlib

from pipeline.errors import InputError
from pipeline.parallel import open_client


def add_task_options(p: argparse.ArgumentParser, workers_help: str, scheduler_help: str) -> None:
    """``--workers N`` or ``--scheduler ADDRESS`` (never both)."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help=workers_help)
    where.add_argument("--scheduler", default=None, metavar="ADDRESS", help=scheduler_help)


def check_workers(args) -> None:
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")


def task_client(stack: contextlib.ExitStack, args, workers: bool = True):
    """The Dask client the options ask for (entered on ``stack``), or None.
    ``workers=False``: only a scheduler means Dask (the command's --workers is its own pool)."""
    n = args.workers if workers else None
    if n is None and args.scheduler is None:
        return None
    return stack.enter_context(open_client(n, args.scheduler))


def check_run_names(run_dirs) -> None:
    """Run folders of one command must have distinct names: each keeps its processed
    folder under ROOT/data/processed/<name>/."""
    from pathlib import Path

    names = {}
    for d in run_dirs:
        n = Path(d).resolve().name
        if n in names:
            raise InputError(f"{d}: two runs named '{n}' ({names[n]} too): their processed "
                             f"folders would clash")
        names[n] = d


def cluster_description(args, client) -> str:
    """Where the tasks ran, for the outputs: the scheduler, or the LocalCluster's size."""
    if args.scheduler:
        return f"scheduler {args.scheduler}"
    return f"LocalCluster, {len(client.scheduler_info()['workers'])} worker processes"
