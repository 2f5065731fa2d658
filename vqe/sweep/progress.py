"""The sweep's progress on stderr: a bar on a terminal, a line at a steady interval elsewhere.

On a terminal, tqdm's bar: points done / total, turns per second, time left. Off a terminal
(``nohup``, a SLURM job's log, a notebook cell, ``2> file``), where a bar would be one line
rewritten in place or nothing at all, one plain line every :data:`LINE_SECONDS` seconds (a sweep
shorter than that prints only its summary)::

    ch5_m2_noise: 5/12 points (2 before this run), 9 trials, 3.1e+06 turns/s, 1m30s elapsed,
    eta 2m06s

(one line, wrapped here). The time left is the rate of points finished in this run (points per
second since it started) applied to the points still to do; turns per second counts the turns
of the trials this run computed (all workers together; on an episodic task, the steps its
episodes really ran, vqe.sweep.driver.steps_run).
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TextIO

from tqdm import tqdm

LINE_SECONDS = 30.0  # off a terminal: one progress line this often


def duration(seconds: float) -> str:
    """``45s``, ``2m06s``, ``3h02m`` (seconds >= 0)."""
    s = int(round(seconds))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"


class Progress:
    """Points done out of ``total`` (``initial`` were done before this run started), shown
    only if ``enabled`` (``launcher.progress``): as a tqdm bar when ``stream`` (default stderr)
    is a terminal, else as a line every ``interval`` seconds (default :data:`LINE_SECONDS`)
    from a daemon thread, so that a long trial does not silence it."""

    def __init__(self, total: int, initial: int, enabled: bool, desc: str = "sweep",
                 stream: TextIO | None = None, interval: float | None = None) -> None:
        self.total, self.initial, self.desc = total, initial, desc
        self.done, self.trials, self.turns = initial, 0, 0
        self.start = time.monotonic()
        self.stream = sys.stderr if stream is None else stream
        self.bar = None
        self._stop = threading.Event()
        self._thread = None
        if not enabled:
            return
        if _isatty(self.stream):
            self.bar = tqdm(total=total, initial=initial, unit="pt", desc=desc, file=self.stream,
                            dynamic_ncols=True, smoothing=0.05, mininterval=0.5)
        else:
            every = LINE_SECONDS if interval is None else interval
            self._thread = threading.Thread(target=self._lines, args=(every,),
                                            name="vqe-progress", daemon=True)
            self._thread.start()

    def rate(self) -> float:
        """Turns per second of the trials this run computed."""
        return self.turns / max(time.monotonic() - self.start, 1e-9)

    def line(self) -> str:
        """The progress line (off a terminal)."""
        elapsed = time.monotonic() - self.start
        new = self.done - self.initial
        eta = "?" if new <= 0 else duration((self.total - self.done) * elapsed / new)
        return (f"{self.desc}: {self.done}/{self.total} points ({self.initial} before this run), "
                f"{self.trials} trials, {self.rate():.3g} turns/s, {duration(elapsed)} elapsed, "
                f"eta {eta}")

    def _lines(self, interval: float) -> None:
        while not self._stop.wait(interval):
            print(self.line(), file=self.stream, flush=True)

    def trial_done(self, turns: int) -> None:
        self.trials += 1
        self.turns += turns
        if self.bar is not None:
            self.bar.set_postfix_str(f"{self.rate():.3g} turns/s", refresh=False)

    def point_done(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed file
        return False
