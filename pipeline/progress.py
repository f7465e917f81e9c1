"""Progress bars on stderr, drawn by tqdm.

The one policy of the project's long loops (tracking, rendering, the
studies' searches): a bar on stderr, none with ``--quiet`` (``enabled``
False), and none where the stream is not a terminal (a log file, CI) unless
asked with the environment variable ``WATERENTRY_PROGRESS=1``. Short jobs
stay silent: the bar appears after ``delay_s`` seconds of work.

    with Progress(n, "tracking", enabled=not quiet) as bar:
        for ...:
            bar.update()
"""

from __future__ import annotations

import os
import sys

ENV_FORCE = "WATERENTRY_PROGRESS"


def wanted(stream, enabled: bool = True) -> bool:
    """Whether a bar is drawn on ``stream``."""
    if not enabled:
        return False
    if os.environ.get(ENV_FORCE, "").strip() in ("1", "true", "yes", "always"):
        return True
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


class Progress:
    """A tqdm bar under the project's policy (module docstring)."""

    def __init__(self, total: int | None, label: str, enabled: bool = True,
                 delay_s: float = 2.0, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.n = 0
        self._bar = None
        if wanted(self.stream, enabled):  # tqdm imported only for a bar drawn
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, file=self.stream, delay=delay_s,
                             unit="it", dynamic_ncols=False, ncols=100, leave=True)

    def update(self, k: int = 1) -> None:
        self.n += k
        if self._bar is not None:
            self._bar.update(k)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
