"""Reading CSV tables with one-line errors that name the file and what it holds."""

from __future__ import annotations

from pathlib import Path

from pipeline.errors import InputError


def read_csv(path: Path, what: str, columns: tuple[str, ...] = ()):
    """A CSV file as a DataFrame; InputError when missing, empty, unreadable, lacking
    ``columns`` or without rows."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {what} not found")
    try:
        df = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: {what} is empty") from None
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{path}: {what} cannot be read as CSV ({msg})") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise InputError(f"{path}: {what} lacks column(s) {', '.join(missing)}")
    if df.empty:
        raise InputError(f"{path}: {what} has no rows")
    return df


def read_numeric_csv(path: Path, what: str) -> tuple[list[str], list[list[float]]]:
    """A small all-numeric CSV table (a header line, then numbers) without pandas.

    Returns the header and the rows as floats (blank lines skipped);
    InputError when the file is missing, unreadable, without rows, or holds
    a value that is not a number. For tables read on a command's critical
    path (a body's shape table before a video is decoded: importing pandas
    costs about a third of a second).
    """
    import csv

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {what} not found")
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            lines = [row for row in csv.reader(fh) if any(c.strip() for c in row)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: {what} cannot be read as CSV ({type(exc).__name__})") from None
    if not lines:
        raise InputError(f"{path}: {what} cannot be read as CSV (empty file)")
    header, body = [c.strip() for c in lines[0]], lines[1:]
    if not body:
        raise InputError(f"{path}: {what} has no rows")
    try:
        rows = [[float(c) for c in row] for row in body]
    except ValueError:
        raise InputError(f"{path}: {what} holds non-numeric values") from None
    return header, rows
