"""Progress bar over simulated time (tqdm on stderr), the ``progress`` callback of a run."""

from __future__ import annotations

import sys


class TimeBar:
    """Callable ``bar(t, t_end)`` drawing a tqdm bar of simulated seconds; ``close()`` ends it."""

    def __init__(self, desc: str = "simulated time", enabled: bool = True):
        self.desc, self.enabled = desc, enabled
        self.bar = None

    def __call__(self, t: float, t_end: float) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=t_end, unit="s", file=sys.stderr, desc=self.desc,
                            bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s "
                                       "[{elapsed}<{remaining}]")
        self.bar.n = min(t, t_end)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
