"""Estimate named model coefficients from the measured under-water tracks of runs.

`waterentry fit --list` prints the named coefficients of the model, one per
line: NAME DEFAULT UNIT description (docs/model.md, Named coefficients).
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--list", action="store_true",
                   help="print the named coefficients (NAME DEFAULT UNIT description) and exit")


def run(args) -> int:
    from pipeline.model.named import list_lines

    if args.list:
        print("\n".join(list_lines()))
        return 0
    return 0
