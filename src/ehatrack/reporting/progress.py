"""Progress of long jobs on stderr."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """Periodic progress lines on stderr (silent when ``enabled`` is False)."""

    def __init__(self, total: int, label: str, enabled: bool = True, stream=None):
        self.total, self.label, self.enabled = total, label, enabled
        self.stream = stream or sys.stderr
        self.done = 0
        self.t0 = time.perf_counter()

    def step(self, what: str) -> None:
        """Report one finished unit of work."""
        self.done += 1
        if self.enabled:
            width = 24
            filled = int(width * self.done / max(self.total, 1))
            bar = "#" * filled + "-" * (width - filled)
            print(
                f"{self.label} [{bar}] {self.done}/{self.total} {what} ({time.perf_counter() - self.t0:.2f} s)",
                file=self.stream,
                flush=True,
            )
