"""The overhead benchmark runs and reports consistent numbers (the 300-point figure itself is
measured by `make bench`; here a small sweep)."""

from __future__ import annotations

import pytest

from benchmarks.sweep_overhead import cpu_ticks, measure, steal_fraction


@pytest.mark.slow
def test_overhead_benchmark_reports_its_ratio():
    r = measure(points=6, trials=2, episodes=2, turns=20_000, n_jobs=2)
    assert r["points"] == 6 and r["workers"] == 2
    assert r["compute_s"] > 0 and r["wall_s"] > 0
    assert r["ratio"] == pytest.approx(r["wall_s"] / (r["compute_s"] / r["workers"]), rel=1e-2)
    assert r["driver_cpu_ms_per_point"] > 0
    if r["steal_fraction"] is not None:  # Linux
        assert 0.0 <= r["steal_fraction"] <= 1.0
        assert r["ratio_without_steal"] == pytest.approx(
            r["ratio"] * (1 - r["steal_fraction"]), rel=1e-3)


def test_steal_fraction_from_proc_stat(tmp_path):
    stat = tmp_path / "stat"
    stat.write_text("cpu  100 0 20 300 0 0 0 80 0 0\ncpu0 1 2 3\n")
    before = cpu_ticks(str(stat))
    assert before == [100, 0, 20, 300, 0, 0, 0, 80]
    after = [150, 0, 30, 320, 0, 0, 0, 100]  # 100 ticks later, 20 of them stolen
    assert steal_fraction(before, after) == pytest.approx(0.2)
    assert steal_fraction(before, None) is None
    assert cpu_ticks(str(tmp_path / "missing")) is None
