"""Progress bars on stderr (tqdm): simulated time of a run, jobs of a sweep."""

from __future__ import annotations

import os
import sys

#: Seconds between redraws when stderr is not a terminal (a log file of a batch
#: job or of ``nohup``): a bar redrawn ten times a second there fills the log.
#: ``TQDM_MININTERVAL`` in the environment sets it instead.
LOG_INTERVAL = 30.0


def tqdm_bar(**kwargs):
    """A tqdm bar on stderr, redrawn every :data:`LOG_INTERVAL` s into a log file."""
    from tqdm import tqdm

    if not sys.stderr.isatty():
        kwargs.setdefault("mininterval",
                          float(os.environ.get("TQDM_MININTERVAL", LOG_INTERVAL)))
    return tqdm(file=sys.stderr, **kwargs)


class TimeBar:
    """Callable ``bar(t, t_end)`` drawing a tqdm bar of simulated seconds; ``close()`` ends it."""

    def __init__(self, desc: str = "simulated time", enabled: bool = True):
        self.desc, self.enabled = desc, enabled
        self.bar = None

    def __call__(self, t: float, t_end: float) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            self.bar = tqdm_bar(total=t_end, unit="s", desc=self.desc,
                                bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s "
                                           "[{elapsed}<{remaining}]")
        self.bar.n = min(t, t_end)
        self.bar.update(0)  # redraws at most every ``mininterval``

    def close(self) -> None:
        """End the bar (again: nothing)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
