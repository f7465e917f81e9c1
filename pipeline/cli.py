"""Command line: ``waterentry <command> ...`` (also ``python -m pipeline``).

Each command lives in its own module under :mod:`pipeline.commands`, which
defines ``add_arguments(parser)`` and ``run(args) -> int``. Expected errors
(:class:`pipeline.errors.WaterEntryError`) are printed as one line, without a
traceback, and end the process with the error's exit code (2 for bad input).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings

from pipeline import __version__
from pipeline.errors import WaterEntryError

# command name -> (module under pipeline.commands, one-line help)
COMMANDS = {
    "simulate": ("simulate", "simulate a water entry from an entry state"),
    "synth": ("synth", "render a synthetic run folder with exact ground truth"),
    "calibrate": ("calibrate", "calibrate a camera (lens and trajectory plane) from a chessboard"),
    "track": ("track", "track head, tail, CG and slope angle in a video"),
    "entry-state": ("entry_state", "regress an on-shore track to the water-entry state"),
    "accel": ("accel", "read, filter and summarise an accelerometer MCAP log"),
    "validate": ("validate", "run the whole pipeline on a run folder and write the report"),
    "campaign": ("campaign", "validate many runs as Dask tasks and write one report across them"),
    "fit": ("fit", "estimate named model coefficients from the under-water tracks of runs"),
    "sweep": ("sweep", "parametric study of initial angle of attack or pitch rate"),
    "optimize": ("optimize", "optimal initial pitch rate for zero angle of attack (Eq. 26)"),
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The command line; with ``only``, just that command's module is imported and gets
    its arguments (the others are listed with their help), so a command starts fast."""
    parser = argparse.ArgumentParser(
        prog="waterentry",
        description="Water-entry tests of slender vehicles: from videos and an "
                    "accelerometer log to a validated model and a report.")
    parser.add_argument("--version", action="version", version=f"waterentry {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_) in COMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name, help=help_)
            continue
        try:
            mod = importlib.import_module(f"pipeline.commands.{module}")
        except ModuleNotFoundError as exc:
            if exc.name == f"pipeline.commands.{module}":
                continue  # command not part of this build
            raise
        p = sub.add_parser(name, help=help_, description=(mod.__doc__ or help_).strip())
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _command(argv: list[str]) -> str | None:
    """The command named on the command line (the first word that is one), else None."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"waterentry: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(only=_command(argv) or "")
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help(sys.stderr)
        return 2
    warnings.showwarning = _one_line_warning
    try:
        return int(args._run(args) or 0)
    except WaterEntryError as exc:
        print(f"waterentry {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"waterentry {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # stdout closed early (e.g. piped into `head`): not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
