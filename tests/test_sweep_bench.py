"""The overhead benchmark runs and reports consistent numbers (the 300-point figure itself is
measured by `make bench`; here a small sweep)."""

from __future__ import annotations

import pytest

from vqe.sweep.bench import measure


@pytest.mark.slow
def test_overhead_benchmark_reports_its_ratio():
    r = measure(points=6, trials=2, episodes=2, turns=20_000, n_jobs=2)
    assert r["points"] == 6 and r["workers"] == 2
    assert r["compute_s"] > 0 and r["wall_s"] > 0
    assert r["ratio"] == pytest.approx(r["wall_s"] / (r["compute_s"] / r["workers"]), rel=1e-2)
    assert r["driver_cpu_ms_per_point"] > 0
