"""The sweep's progress bar (stderr): points done / total, turns per second, time left."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm


class Progress:
    """Points done out of ``total`` (``initial`` were done before this run started).

    The time left is tqdm's estimate from the rate of points finished in this run; turns per
    second counts the turns of the trials this run computed (all workers together). Shown
    only when stderr is a terminal (and ``launcher.progress`` is true).
    """

    def __init__(self, total: int, initial: int, enabled: bool, desc: str = "sweep") -> None:
        self.turns = 0
        self.start = time.monotonic()
        self.bar = tqdm(
            total=total, initial=initial, unit="pt", desc=desc,
            disable=None if enabled else True,  # None: tqdm hides it when stderr is no TTY
            file=sys.stderr, dynamic_ncols=True, smoothing=0.05, mininterval=0.5,
        )

    def trial_done(self, turns: int) -> None:
        self.turns += turns
        rate = self.turns / max(time.monotonic() - self.start, 1e-9)
        self.bar.set_postfix_str(f"{rate:.3g} turns/s", refresh=False)

    def point_done(self) -> None:
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()
