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
