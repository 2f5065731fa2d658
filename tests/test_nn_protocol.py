"""ch3_nn's timing protocols (docs/nn.md, "Timing protocol"): ``nn.protocol=min`` measures the
same answers as the default, times by the minimum CPU time, and measures resident memory in
children forked from a warm server."""

from __future__ import annotations

import numpy as np
import pytest

from vqe.config import ConfigError
from vqe.nn.bench import COLUMNS, _timed, run_point, settled
from vqe.nn.config import NNConfig, validate_nn
from vqe.nn.memory import ForkServer, measure_build_rss

TIMING = ["build_s", "query_s", "rss_bytes", "peak_rss_bytes"]


def test_min_of_the_runs_and_the_same_stopping_rule():
    ticks = iter([0.0, 5.0, 5.0, 7.0, 7.0, 10.0, 10.0, 11.5])  # runs of 5, 2, 3, 1.5 s
    calls = []
    best, out, runs = _timed(lambda: calls.append(1) or len(calls), 4, 0.0,
                             lambda: next(ticks), min)
    assert (best, out, runs) == (1.5, 4, 4)
    ticks = iter([0.0, 5.0, 5.0, 7.0])
    assert _timed(lambda: None, 4, 6.0, lambda: next(ticks), min)[::2] == (2.0, 2)  # 7 >= 6


def test_the_precision_rule_stops_once_the_minimum_is_reproduced():
    """nn.precision: the series stops at the first run that brings the two fastest within
    (1 + precision); 0 is the old rule (every repeat, or the time budget)."""
    assert not settled([1.0], 0.05) and not settled([1.0, 1.0], 0.0)
    assert settled([1.0, 1.05], 0.05) and settled([1.05, 1.0], 0.05)
    assert not settled([1.0, 1.06], 0.05) and settled([1.3, 1.0, 1.04], 0.05)
    ticks = iter([0.0, 5.0, 5.0, 7.0, 7.0, 9.125, 9.125, 10.5])  # runs of 5, 2, 2.125, 1.375 s
    # 2.125 <= 2 * 1.0625 after the third run
    assert _timed(lambda: None, 4, 0.0, lambda: next(ticks), min, 0.0625)[::2] == (2.0, 3)
    ticks = iter([0.0, 5.0, 5.0, 7.0, 7.0, 9.125, 9.125, 10.5])
    assert _timed(lambda: None, 4, 0.0, lambda: next(ticks), min, 0.04)[::2] == (1.375, 4)
    ticks = iter([0.0, 5.0, 5.0, 7.0, 7.0, 9.125, 9.125, 10.5])
    assert _timed(lambda: None, 4, 6.0, lambda: next(ticks), min, 0.5)[::2] == (2.0, 2)


def test_the_precision_rule_changes_only_the_timing_columns():
    base = {"method": "lsh", "arrangement": "uniform", "n_sites": 400, "dims": 6,
            "queries": 40, "repeats": 4, "protocol": "min"}
    old = run_point({"nn": base, "seed": 3}, trial=0)
    new = run_point({"nn": {**base, "precision": 0.5}, "seed": 3}, trial=0)
    assert new.status[0] == "ok" and 2 <= new.repeats[0] <= 4
    keep = [*TIMING, "repeats"]
    assert old.drop(columns=keep).equals(new.drop(columns=keep))
    with pytest.raises(ConfigError, match="nn.precision"):
        validate_nn(NNConfig(precision=1.0))


def test_large_site_sets_are_kept_on_disk_byte_for_byte(tmp_path, monkeypatch):
    """A radius set is written once (vqe.nn.bench.site_cache_dir) and loaded by the next
    process as the same bytes; a file that does not hold the set is made again (and
    replaced); VQE_NN_SITE_CACHE empty: no file."""
    from vqe.nn import bench
    from vqe.nn.sites import make_sites

    monkeypatch.setenv("VQE_NN_SITE_CACHE", str(tmp_path))
    monkeypatch.setattr(bench, "DISK_MIN_VALUES", 0)
    nn = NNConfig(arrangement="radius", n_sites=300, dims=3)
    want = make_sites("radius", 300, 3, np.random.default_rng(np.random.SeedSequence(9)))
    bench.clear_caches()
    first = bench.point_sites(nn, 9)
    (path,) = tmp_path.glob("radius-300x3-*.npy")
    bench.clear_caches()  # the next worker: from the file
    monkeypatch.setattr(bench, "make_sites", None)  # would fail if called
    again = bench.point_sites(nn, 9)
    assert first.tobytes() == want.tobytes() == again.tobytes()
    np.save(path, want[:10])  # not the set: made again
    monkeypatch.undo()
    monkeypatch.setenv("VQE_NN_SITE_CACHE", str(tmp_path))
    monkeypatch.setattr(bench, "DISK_MIN_VALUES", 0)
    bench.clear_caches()
    assert bench.point_sites(nn, 9).tobytes() == want.tobytes()
    assert np.load(path).shape == (300, 3)
    monkeypatch.setenv("VQE_NN_SITE_CACHE", "")
    bench.clear_caches()
    assert bench.point_sites(nn, 10).shape == (300, 3)
    assert len(list(tmp_path.glob("*.npy"))) == 1
    bench.clear_caches()


def test_the_protocols_measure_the_same_answers():
    base = {"method": "kdtree", "arrangement": "jittered", "n_sites": 300, "dims": 4,
            "queries": 50, "repeats": 3}
    median = run_point({"nn": base, "seed": 2}, trial=1)
    minimum = run_point({"nn": {**base, "protocol": "min"}, "seed": 2}, trial=1)
    assert list(minimum.columns) == list(COLUMNS) and minimum.status[0] == "ok"
    assert median.drop(columns=TIMING).equals(minimum.drop(columns=TIMING))
    assert minimum.query_s[0] > 0 and minimum.build_s[0] > 0


def test_an_unknown_protocol_is_a_one_line_error():
    with pytest.raises(ConfigError, match="nn.protocol"):
        validate_nn(NNConfig(protocol="mean"))


@pytest.mark.slow
def test_forked_children_measure_memory_like_fresh_ones():
    """The server's children against the structure's own count, as the fresh children are
    held (tests/test_nn_bench.py: within -10 % / +30 % at a few MiB), and a failing child is
    one error that leaves the server serving."""
    sites = np.random.default_rng(0).random((40_000, 8))
    server = ForkServer.shared()
    try:
        for method in ("brute", "kdtree", "lsh"):
            rss = measure_build_rss(method, sites, forked=True)
            assert 0.9 <= rss["rss_bytes"] / rss["nbytes"] <= 1.3, (method, rss)
            assert rss["peak_rss_bytes"] >= rss["rss_bytes"]
        with pytest.raises(RuntimeError, match="memory child failed"):
            measure_build_rss("mdtree", sites[:10], forked=True)
        assert ForkServer.shared() is server  # still the same server, still answering
        row = run_point({"nn": NNConfig(method="brute", arrangement="uniform", n_sites=40_000,
                                        dims=8, queries=20, repeats=1, rss_trials=1,
                                        protocol="min"), "seed": 0}).iloc[0]
        assert row.status == "ok" and 0.9 <= row.rss_bytes / row.bytes <= 1.3, row.message
    finally:
        server.close()
    assert server.proc.poll() is not None  # stopped
