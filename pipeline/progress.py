"""A minimal progress bar on stderr (no dependency)."""

from __future__ import annotations

import sys
import time


class Progress:
    """Progress bar for long loops.

    Draws on stderr only after ``delay_s`` seconds of work (short jobs stay
    silent) and only when enabled. Use as a context manager::

        with Progress(n, "tracking", enabled=not quiet) as bar:
            for ...:
                bar.update()
    """

    def __init__(self, total: int | None, label: str, enabled: bool = True,
                 delay_s: float = 2.0, stream=None):
        self.total = total
        self.label = label
        self.enabled = enabled
        self.delay_s = delay_s
        self.stream = stream if stream is not None else sys.stderr
        self.n = 0
        self._t0 = time.monotonic()
        self._last = 0.0
        self._drawn = False
        # On a terminal the bar redraws in place; in a log file it writes a
        # plain line now and then instead of a stream of carriage returns.
        isatty = getattr(self.stream, "isatty", None)
        self._tty = bool(isatty and isatty())
        self._every_s = 0.2 if self._tty else 10.0

    def update(self, k: int = 1) -> None:
        self.n += k
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._t0 < self.delay_s or now - self._last < self._every_s:
            return
        self._last = now
        self._draw(now)

    def _draw(self, now: float) -> None:
        rate = self.n / max(now - self._t0, 1e-9)
        if self.total:
            frac = min(self.n / self.total, 1.0)
            bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
            eta = (self.total - self.n) / rate if rate > 0 else float("inf")
            msg = f"{self.label}: [{bar}] {self.n}/{self.total} {rate:.0f}/s eta {eta:.0f}s"
        else:
            msg = f"{self.label}: {self.n} {rate:.0f}/s"
        self.stream.write("\r" + msg if self._tty else msg + "\n")
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        if self.enabled and self._drawn:
            self._draw(time.monotonic())
            if self._tty:
                self.stream.write("\n")
            self.stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
