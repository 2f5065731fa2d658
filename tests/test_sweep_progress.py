"""The sweep's progress off a terminal (nohup, SLURM, a notebook cell): a line at a steady
interval with points done / total, trials, turns per second, elapsed time and time left."""

from __future__ import annotations

import io
import re
import time

import pytest
from test_sweep_faults import grid

from vqe.sweep import progress, run_sweep
from vqe.sweep.progress import Progress, duration
from vqe.trial import run_trial

LINE = re.compile(r"^(?P<desc>\S+): (?P<done>\d+)/(?P<total>\d+) points \((?P<before>\d+) before "
                  r"this run\), (?P<trials>\d+) trials, (?P<rate>\S+) turns/s, (?P<elapsed>\S+) "
                  r"elapsed, eta (?P<eta>\S+)$")


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def wait_for_lines(stream: io.StringIO, n: int, timeout: float = 10.0) -> list[str]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        lines = stream.getvalue().splitlines()
        if len(lines) >= n:
            return lines
        time.sleep(0.01)
    pytest.fail(f"fewer than {n} progress lines in {timeout} s: {stream.getvalue()!r}")


def test_off_a_terminal_a_line_comes_at_each_interval_with_the_counts():
    out = io.StringIO()
    bar = Progress(total=10, initial=2, enabled=True, desc="ch5_m2_noise", stream=out,
                   interval=0.05)
    first = LINE.match(wait_for_lines(out, 1)[0])
    assert first and first["eta"] == "?"  # nothing finished in this run yet
    assert (first["desc"], first["done"], first["total"], first["before"], first["trials"]) == (
        "ch5_m2_noise", "2", "10", "2", "0")
    for _ in range(3):
        bar.trial_done(1_000_000)
    bar.point_done()
    bar.point_done()
    n = len(out.getvalue().splitlines())
    last = LINE.match(wait_for_lines(out, n + 1)[-1])
    assert (last["done"], last["trials"]) == ("4", "3")
    assert float(last["rate"]) > 0 and last["eta"] != "?"
    bar.close()
    count = len(out.getvalue().splitlines())
    time.sleep(0.2)  # closed: the thread is gone, no more lines
    assert len(out.getvalue().splitlines()) == count
    assert all(LINE.match(line) for line in out.getvalue().splitlines())


def test_the_time_left_is_the_points_still_to_do_at_this_runs_rate(monkeypatch):
    bar = Progress(total=10, initial=2, enabled=False)
    bar.start = time.monotonic() - 60.0  # a minute ago
    for _ in range(4):
        bar.point_done()
    assert LINE.match(bar.line())["eta"] == duration(4 * 60.0 / 4)  # 4 left, 4 a minute
    assert (duration(45), duration(126), duration(10920)) == ("45s", "2m06s", "3h02m")


def test_a_terminal_gets_the_bar_and_no_lines_and_disabled_gets_nothing():
    tty = Terminal()
    bar = Progress(total=3, initial=0, enabled=True, stream=tty, interval=0.01)
    bar.point_done()
    bar.close()
    assert bar._thread is None and "1/3" in tty.getvalue() and not LINE.search(tty.getvalue())
    quiet = io.StringIO()
    bar = Progress(total=3, initial=0, enabled=False, stream=quiet, interval=0.01)
    time.sleep(0.05)
    bar.close()
    assert quiet.getvalue() == ""


def slow_trial(cfg, trial):
    time.sleep(0.3)
    return run_trial(cfg, trial)


def test_a_sweep_off_a_terminal_prints_progress_lines(tmp_path, monkeypatch, capfd):
    """run_sweep with stderr a file, as under nohup: lines while the trials run."""
    monkeypatch.setattr(progress, "LINE_SECONDS", 0.1)
    points = grid(tmp_path, ns=(4, 6), trials=2, launcher__progress=True)
    summary = run_sweep(points, trial_fn=slow_trial)
    assert summary.ok == 4
    lines = [LINE.match(x) for x in capfd.readouterr().err.splitlines()]
    lines = [m for m in lines if m]
    assert len(lines) >= 3, lines
    assert {m["desc"] for m in lines} == {"tiny"} and {m["total"] for m in lines} == {"2"}
    assert [int(m["trials"]) for m in lines] == sorted(int(m["trials"]) for m in lines)


def test_an_episodic_trial_counts_the_steps_its_episodes_ran():
    """The rate counts real steps on a task (episodes end early), the budget elsewhere."""
    from types import SimpleNamespace

    import numpy as np

    from vqe.sweep.driver import steps_run

    point = SimpleNamespace(turns=3 * 1)  # budget: 3 episodes x turns 1 (not read by a task)
    task = SimpleNamespace(extra={"steps": np.array([200, 87, 113], np.int64)})
    assert steps_run(point, task) == 400
    thesis = SimpleNamespace(extra={"merged": np.zeros(3)})
    assert steps_run(SimpleNamespace(turns=3 * 10**5), thesis) == 3 * 10**5
