"""Progress lines for long tasks that run without a terminal (logs, batch jobs).

An interactive terminal shows rich's live bar; a log gets a line such as
``trials 120/400 (1.9 per s, about 2 min 27 s left)`` through :mod:`logging` every
``every_s`` seconds and at the end.  Hydra sends INFO lines to the console and to the job's log
file (``cli.log`` in the run dir).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

LOG = logging.getLogger("graspaff.progress")


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    minutes, s = divmod(seconds, 60)
    hours, m = divmod(minutes, 60)
    if hours:
        return f"{hours} h {m} min"
    return f"{m} min {s} s" if m else f"{s} s"


class ProgressLog:
    """``what`` done ``done`` of ``total`` times; :meth:`advance` logs a line at most every
    ``every_s`` seconds (and always at the last one) when ``enabled``."""

    def __init__(
        self,
        what: str,
        total: int,
        done: int = 0,
        every_s: float = 30.0,
        enabled: bool = True,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.what, self.total, self.done = what, total, done
        self.every_s, self.enabled, self.clock = every_s, enabled, clock
        self.start_done = done
        self.start = self.last = clock()

    def line(self) -> str:
        elapsed = self.clock() - self.start
        new = self.done - self.start_done
        text = f"{self.what} {self.done}/{self.total}"
        if new > 0 and elapsed > 0:
            rate = new / elapsed
            left = (self.total - self.done) / rate
            text += f" ({rate:.2g} per s, about {_duration(left)} left)"
        return text

    def advance(self, n: int = 1, note: str = "") -> None:
        self.done += n
        now = self.clock()
        if not self.enabled or (now - self.last < self.every_s and self.done < self.total):
            return
        self.last = now
        LOG.info(self.line() + (f": {note}" if note else ""))
