"""The chapter 3 benchmark: a well-formed tidy table on a tiny case, and measured memory."""

from __future__ import annotations

import numpy as np
import pytest

from vqe.config import ConfigError
from vqe.nn import METHODS
from vqe.nn.bench import (
    COLUMNS,
    EXTRA_COLUMNS,
    _median_time,
    clear_caches,
    run_point,
    run_trial,
    table,
)
from vqe.nn.config import NN_ARRANGEMENTS, NN_METHODS, NNConfig, validate_nn
from vqe.nn.sites import ARRANGEMENTS
from vqe.result import EPISODE_COLUMNS

TIMING = ["build_s", "query_s", "rss_bytes", "peak_rss_bytes"]


def test_schema_lists_match_the_registries():
    assert set(NN_METHODS) == set(METHODS) and tuple(NN_ARRANGEMENTS) == tuple(ARRANGEMENTS)


def test_table_is_tidy_and_exact_methods_are_exact():
    df = table(["brute", "kdtree", "grid", "lsh"], ["lattice", "radius"], [64], [2, 4],
               queries=40, repeats=2)
    assert list(df.columns) == list(COLUMNS)
    assert {c: str(t) for c, t in df.dtypes.items()} == {c: str(t) for c, t in COLUMNS.items()}
    assert len(df) == 4 * 2 * 1 * 2
    ok = df[df.status == "ok"]
    assert set(df.status) <= {"ok", "unavailable"} and set(ok.method) >= {"brute", "kdtree", "lsh"}
    assert (df[df.status == "unavailable"].method == "grid").all()
    assert (ok.build_s >= 0).all() and (ok.query_s > 0).all() and (ok.bytes > 0).all()
    exact = ok[ok.method != "lsh"]
    assert (exact.recall == 1.0).all() and (exact.index_agree == 1.0).all()
    lsh = ok[ok.method == "lsh"]
    assert lsh.recall.between(0, 1).all() and (lsh.candidates > 0).all()
    assert (ok.n_queries == 40).all() and (df.n_sites == 64).all()
    # brute force holds exactly its sites: 64 x D float64
    assert (ok[ok.method == "brute"].bytes == 64 * ok[ok.method == "brute"].dims * 8).all()


def test_run_point_is_deterministic_but_for_timings():
    cfg = {"nn": {"method": "lsh", "arrangement": "jittered", "n_sites": 80, "dims": 6,
                  "queries": 30, "repeats": 1}, "seed": 3}
    a = run_point(cfg, trial=1)
    clear_caches()  # regenerate the site set and exact answers, do not reuse them
    b = run_point(cfg, trial=1)
    assert a.drop(columns=TIMING).equals(b.drop(columns=TIMING))
    c = run_point(cfg, trial=2)
    assert c.seed[0] != a.seed[0]


def test_time_budget_stops_repeats_early_and_keeps_the_answers():
    calls = []
    med, out, runs = _median_time(lambda: calls.append(1) or len(calls), 5, budget=1e-9)
    assert (runs, out, len(calls)) == (1, 1, 1)  # the first run already reached the budget
    assert _median_time(lambda: None, 4, budget=0.0)[2] == 4  # no budget: every repeat
    cfg = {"nn": {"method": "kdtree", "arrangement": "uniform", "n_sites": 300, "dims": 5,
                  "queries": 50, "repeats": 4}, "seed": 1}
    full = run_point(cfg, trial=0)
    cfg["nn"]["time_budget"] = 1e-9
    short = run_point(cfg, trial=0)
    assert full.repeats[0] == 4 and short.repeats[0] == 1
    same = [c for c in COLUMNS if c not in TIMING and c != "repeats"]
    assert full[same].equals(short[same])


def test_bad_config_is_one_line_error():
    with pytest.raises(ConfigError, match="nn.method"):
        validate_nn(NNConfig(method="mdtree"))
    with pytest.raises(ConfigError, match="unknown key nn.sites"):
        run_point({"nn": {"sites": 5}, "seed": 0})


@pytest.mark.parametrize("method", ["brute", "kdtree", "lsh"])
def test_memory_is_measured_and_matches_nbytes(method):
    """Resident memory kept by a build (child process) against the structure's own count:
    within -10% / +30% at a few MiB (page and allocator granularity; measured ratios on the
    dev machine were 1.00-1.13)."""
    cfg = NNConfig(method=method, arrangement="uniform", n_sites=40_000, dims=8, queries=20,
                   repeats=1, rss_trials=1)
    row = run_point({"nn": cfg, "seed": 0}).iloc[0]
    assert row.status == "ok", row.message
    ratio = row.rss_bytes / row.bytes
    assert 0.9 <= ratio <= 1.3, f"{method}: rss {row.rss_bytes} vs nbytes {row.bytes}"
    assert row.peak_rss_bytes >= row.rss_bytes
    assert np.isfinite(row.query_s)


def test_run_trial_meets_the_driver_contract():
    cfg = {"nn": {"method": "kdtree", "arrangement": "lattice", "n_sites": 50, "dims": 3,
                  "queries": 20, "repeats": 1}, "seed": 4}
    r = run_trial(cfg, 2)
    assert r.trial == 2 and set(r.episodes) == set(EPISODE_COLUMNS)
    assert all(len(v) == 1 for v in r.episodes.values()) and r.episodes["episode"][0] == 0
    assert r.episodes["n_states"][0] == 50 and set(r.extra) == set(EXTRA_COLUMNS)
    assert r.extra["recall"][0] == 1.0 and r.seed == run_point(cfg, 2).seed[0]
    with pytest.raises(RuntimeError, match="ch3_nn"):
        run_trial({"nn": {"method": "lsh", "arrangement": "radius", "n_sites": 50, "dims": 2,
                          "radius_scale": 50.0, "queries": 5, "repeats": 1}, "seed": 0}, 0)
