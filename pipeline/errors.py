"""Errors a user can act on.

Every error that reaches the command line is one line naming the file (or the
option) and the problem; :func:`pipeline.cli.main` prints it without a traceback
and exits with the error's ``exit_code``.
"""


class WaterEntryError(Exception):
    """Base class of the project's expected errors."""

    exit_code = 2


class InputError(WaterEntryError):
    """Bad input: missing or unreadable file, wrong units, NaN, empty log..."""


class ConfigError(InputError):
    """A run.toml (or another configuration file) that does not validate."""


class ModelError(WaterEntryError):
    """The numerics failed (NaN state, singular mass matrix...)."""

    exit_code = 1
