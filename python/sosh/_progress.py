"""Progress of long calls: tqdm when it is installed (``tqdm.auto``, so notebooks show a
widget), else one line on stderr that a terminal redraws; nothing when quiet."""

from __future__ import annotations

import sys
import time


class Progress:
    """Counts finished units out of ``total``; ``update(done)`` is called by the native
    module about ten times a second while it runs."""

    def __init__(self, label: str, total: int, quiet: bool) -> None:
        self.label, self.total, self.quiet = label, total, quiet
        self._bar = None
        self._last = 0.0
        self._shown = False
        if quiet:
            return
        try:
            from tqdm.auto import tqdm
        except ImportError:
            return
        self._bar = tqdm(total=total, desc=label, unit="trial", leave=False)

    def update(self, done: int) -> None:
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.n = done
            self._bar.refresh()
            return
        now = time.monotonic()
        if sys.stderr.isatty() and (now - self._last > 0.2 or done == self.total):
            self._last = now
            self._shown = True
            sys.stderr.write(f"\r{self.label}: {done}/{self.total} trials")
            sys.stderr.flush()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self._shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
