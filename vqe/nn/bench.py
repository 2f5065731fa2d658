"""The chapter 3 benchmark (thesis 3.3, issue 5 item 2): one tidy row per (method, site set).

:func:`run_point` measures one ch3_nn sweep point (one method on one site set) for the sweep
driver; :func:`table` loops it over a grid for ad-hoc use. Columns (``COLUMNS``, in order):

=============== ======= ==============================================================
method          str     nn.method
arrangement     str     nn.arrangement (vqe.nn.sites)
n_sites, dims   int     size of the site set
build_s         float   seconds to build the structure: the median over up to nn.repeats
                        builds (nn.protocol=median), or their minimum CPU time (min)
query_s         float   seconds per query (a batch of n_queries, over ``repeats``; the
                        median, or the minimum CPU time, likewise)
bytes           int     the structure's own bytes (``nbytes``)
recall          float   fraction of queries answered with a site at the exact nearest
                        distance (1.0 for an exact method; ties count as hits)
n_queries       int     query points per timed batch
seed            int     the trial's derived seed (vqe.seeding.trial_seed(seed, trial))
trial           int     trial index
query_kind      str     nn.query_kind
repeats         int     query batches timed: nn.repeats, or fewer when nn.time_budget > 0
                        and the batches reached it, or (nn.precision > 0) two of them agreed
                        within nn.precision (:func:`settled`; builds are timed the same way)
index_agree     float   fraction of queries whose index equals brute force's (ties -> lowest)
fallback_frac   float   LSH: fraction of queries with no colliding candidate (else 0);
                        LSH recall of hashing alone = recall - fallback_frac when
                        lsh_fallback = brute (those answers are exact)
candidates      float   LSH: mean distinct candidates examined per query (else NaN)
rss_bytes       int     measured RSS kept by one build, in a child process (-1: not
                        measured; measured in trials < nn.rss_trials, vqe.nn.memory; a
                        fresh child, or under nn.protocol=min one forked from a warm server)
peak_rss_bytes  int     measured peak RSS over that build (-1: not measured)
status, message str     ok | unavailable (method cannot run here) | error, and why
=============== ======= ==============================================================

Timings are wall-clock (``time.perf_counter``; CPU time, ``time.process_time``, under
``nn.protocol=min``) and the only non-deterministic columns, with rss; every other column is a
pure function of the configuration and the seed. Compiled code is warmed up on a tiny set
before anything is timed. The protocols: docs/nn.md, "Timing protocol".
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterable, Mapping
from dataclasses import asdict, fields, replace
from functools import lru_cache

import numpy as np
import pandas as pd

from vqe.nn import make_method
from vqe.nn.brute import BruteForce
from vqe.nn.config import NNConfig, method_params, site_params, validate_nn
from vqe.nn.sites import make_queries, make_sites
from vqe.reads import declares
from vqe.seeding import STREAM_SETUP, stream_seed, trial_seed

COLUMNS = {
    "method": "string", "arrangement": "string", "n_sites": "int64", "dims": "int64",
    "build_s": "float64", "query_s": "float64", "bytes": "int64", "recall": "float64",
    "n_queries": "int64", "seed": "uint64", "trial": "int64", "query_kind": "string",
    "repeats": "int64", "index_agree": "float64", "fallback_frac": "float64",
    "candidates": "float64", "rss_bytes": "int64", "peak_rss_bytes": "int64",
    "status": "string", "message": "string",
}
STREAM_SITES = STREAM_SETUP  # the site set: shared by every method of a (seed, trial)
STREAM_QUERIES = 2
STREAM_METHOD = 3  # LSH projections


def _nn_and_seed(cfg) -> tuple[NNConfig, int]:
    """Accept a RunConfig with an ``nn`` field, any object/mapping with nn and seed, or a bare
    NNConfig (seed 0)."""
    if isinstance(cfg, NNConfig):
        return cfg, 0
    get = cfg.get if isinstance(cfg, Mapping) else lambda k, d=None: getattr(cfg, k, d)
    nn, seed = get("nn"), int(get("seed", 0))
    if isinstance(nn, Mapping):
        known = {f.name for f in fields(NNConfig)}
        unknown = sorted(set(nn) - known)
        if unknown:
            from vqe.config import ConfigError

            raise ConfigError(f"unknown key nn.{unknown[0]}: allowed keys are {', '.join(known)}")
        nn = NNConfig(**nn)
    if not isinstance(nn, NNConfig):
        nn = NNConfig(**asdict(nn))
    return nn, seed


# Cache sizes: the three trials' site sets of a point (and their exact answers), so that the
# methods of a (site set, trial), adjacent in the sweep's order, reuse them in a worker.
_CACHED = 4


# Site sets that take long to make (a radius set: about a minute at 10^5 sites in 40-D) are
# also kept on disk, so that the sweep's other worker and later runs load them instead of
# growing them again (each worker of a sweep meets every trial's set). A file is named by the
# set's arguments and a digest of the code that makes it (vqe/nn/sites.py, numpy's version);
# it holds the same array bytes, so the records do not depend on it. VQE_NN_SITE_CACHE: the
# folder (default: <tmp>/vqe-nn-sites); empty: no disk cache.
DISK_ARRANGEMENTS = ("radius",)
DISK_MIN_VALUES = 1 << 17  # n_sites * dims below this: quick to make, not kept on disk


def site_cache_dir() -> str:
    """The disk cache's folder ('' = off): ``$VQE_NN_SITE_CACHE``, else <tmp>/vqe-nn-sites."""
    import os
    import tempfile

    return os.environ.get("VQE_NN_SITE_CACHE", os.path.join(tempfile.gettempdir(),
                                                            "vqe-nn-sites"))


@lru_cache(maxsize=1)
def _code_digest() -> str:
    import hashlib
    import inspect

    import vqe.nn.sites as sites_module

    text = inspect.getsource(sites_module) + np.__version__
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _site_file(key: tuple) -> str:
    import hashlib
    import os

    folder = site_cache_dir()
    if not folder or key[0] not in DISK_ARRANGEMENTS or key[1] * key[2] < DISK_MIN_VALUES:
        return ""
    name = hashlib.sha256(repr((key, _code_digest())).encode()).hexdigest()[:32]
    return os.path.join(folder, f"{key[0]}-{key[1]}x{key[2]}-{name}.npy")


def _load_sites(path: str, n_sites: int, dims: int) -> np.ndarray | None:
    try:
        sites = np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None
    ok = sites.shape == (n_sites, dims) and sites.dtype == np.float64
    return np.ascontiguousarray(sites) if ok else None


def _save_sites(path: str, sites: np.ndarray) -> None:
    """Write atomically (``vqe.records.atomic.replacing``: a reader sees the whole file or
    none); failures only skip the cache."""
    from vqe.records.atomic import replacing

    try:
        with replacing(path) as tmp, open(tmp, "wb") as fh:
            np.save(fh, sites, allow_pickle=False)
    except OSError:
        pass


@lru_cache(maxsize=_CACHED)
def _cached_sites(arrangement: str, n_sites: int, dims: int, seed: int,
                  params: tuple) -> np.ndarray:
    path = _site_file((arrangement, n_sites, dims, seed, params))
    sites = _load_sites(path, n_sites, dims) if path else None
    if sites is None:
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        sites = make_sites(arrangement, n_sites, dims, rng, **dict(params))
        if path:
            _save_sites(path, sites)
    sites.flags.writeable = False
    return sites


def _site_key(nn: NNConfig, seed: int) -> tuple:
    return nn.arrangement, nn.n_sites, nn.dims, seed, tuple(sorted(site_params(nn).items()))


def point_sites(nn: NNConfig, seed: int) -> np.ndarray:
    """The (read-only) site set of a point: depends on the arrangement, sizes and seed only,
    so every method of a trial is measured on the same sites. Cached in the process, and the
    large radius sets on disk too (``site_cache_dir``: the radius set takes about a minute at
    10^5 sites in 40 dimensions)."""
    return _cached_sites(*_site_key(nn, seed))


@lru_cache(maxsize=_CACHED)
def _cached_queries(site_key: tuple, kind: str, n_queries: int, seed: int) -> tuple:
    sites = _cached_sites(*site_key)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    queries = make_queries(kind, n_queries, sites, rng)
    exact_i, exact_d = BruteForce().build(sites).query_with_distance(queries)
    for a in (queries, exact_i, exact_d):
        a.flags.writeable = False
    return queries, exact_i, exact_d


def point_queries(nn: NNConfig, site_seed: int, query_seed: int) -> tuple:
    """(queries, exact nearest indices, exact squared distances) of a point, read-only: a
    function of the site set, the query kind and count and the seed, shared by every method
    (brute force's answers at 10^5 sites in 40-D take seconds). Cached like the sites."""
    return _cached_queries(_site_key(nn, site_seed), nn.query_kind, nn.queries, query_seed)


def clear_caches() -> None:
    """Forget the cached site sets and exact answers (tests: regenerate, do not reuse)."""
    _cached_sites.cache_clear()
    _cached_queries.cache_clear()


def _median_time(fn, repeats: int, budget: float = 0.0,
                 precision: float = 0.0) -> tuple[float, object, int]:
    """(median seconds, last result, runs) of up to ``repeats`` runs of fn, stopping early
    once the runs took ``budget`` seconds in all (budget > 0; at least one run), or once the
    two fastest runs agree within a relative ``precision`` (> 0; :func:`settled`)."""
    return _timed(fn, repeats, budget, time.perf_counter, statistics.median, precision)


def _min_cpu_time(fn, repeats: int, budget: float = 0.0,
                  precision: float = 0.0) -> tuple[float, object, int]:
    """(minimum CPU seconds of this process, last result, runs) of up to ``repeats`` runs of
    fn, stopped like :func:`_median_time` (``nn.protocol=min``, docs/nn.md)."""
    return _timed(fn, repeats, budget, time.process_time, min, precision)


def settled(times: list[float], precision: float) -> bool:
    """The precision rule (``nn.precision`` > 0): at least two runs, and the second fastest
    within ``(1 + precision)`` times the fastest, so the minimum has been reproduced to that
    precision (a disturbance only adds time, docs/nn.md "Timing protocol")."""
    if precision <= 0.0 or len(times) < 2:
        return False
    first, second = sorted(times)[:2]
    return second <= first * (1.0 + precision)


def _timed(fn, repeats: int, budget: float, clock, summary,
           precision: float = 0.0) -> tuple[float, object, int]:
    times, out = [], None
    for _ in range(repeats):
        t0 = clock()
        out = fn()
        times.append(clock() - t0)
        if 0.0 < budget <= sum(times) or settled(times, precision):
            break
    return summary(times), out, len(times)


TIMERS = {"median": _median_time, "min": _min_cpu_time}  # nn.protocol -> its timing rule


def _row(nn: NNConfig, seed: int, trial: int, **values) -> dict:
    row = {"method": nn.method, "arrangement": nn.arrangement, "n_sites": nn.n_sites,
           "dims": nn.dims, "build_s": np.nan, "query_s": np.nan, "bytes": -1,
           "recall": np.nan, "n_queries": nn.queries, "seed": seed, "trial": trial,
           "query_kind": nn.query_kind, "repeats": nn.repeats, "index_agree": np.nan,
           "fallback_frac": 0.0, "candidates": np.nan, "rss_bytes": -1, "peak_rss_bytes": -1,
           "status": "ok", "message": ""}
    row.update(values)
    return row


def frame(rows: list[dict]) -> pd.DataFrame:
    """Rows -> a DataFrame with exactly COLUMNS, in order, with their dtypes."""
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    return df.astype(COLUMNS)


def run_point(cfg, trial: int = 0) -> pd.DataFrame:
    """Measure one ch3_nn sweep point; a one-row DataFrame with COLUMNS.

    cfg: a RunConfig carrying ``nn`` (NNConfig or mapping) and ``seed``, or an NNConfig. A
    method that cannot run here (the grid index not importable) or fails gives a row with
    status ``unavailable`` / ``error`` and the reason, not an exception.
    """
    nn, base_seed = _nn_and_seed(cfg)
    validate_nn(nn)
    ts = trial_seed(base_seed, trial)
    site_seed = stream_seed(ts, STREAM_SITES)
    try:
        sites = point_sites(nn, site_seed)
        queries, exact_i, exact_d = point_queries(nn, site_seed, stream_seed(ts, STREAM_QUERIES))
        params = method_params(nn, stream_seed(ts, STREAM_METHOD))
        if nn.method == "grid":
            from vqe.nn.grid import available

            if not available():
                return frame([_row(nn, ts, trial, status="unavailable",
                                   message="the grid index (vqe.nn.grid) not importable")])
        make_method(nn.method, **params).build(sites[:8]).query(queries[:2])  # warm-up (JIT)
        timer = TIMERS[nn.protocol]
        build_s, method, _ = timer(
            lambda: make_method(nn.method, **params).build(sites), nn.repeats, nn.time_budget,
            nn.precision)
        answers = []
        query_s, _, runs = timer(lambda: answers.append(method.query(queries)), nn.repeats,
                                 nn.time_budget, nn.precision)
        got = answers[0]
        if any(not np.array_equal(got, a) for a in answers[1:]):
            raise RuntimeError("repeated queries gave different answers")
        values = {"build_s": build_s, "query_s": query_s / nn.queries, "repeats": runs,
                  "bytes": method.nbytes, **_accuracy(sites, queries, got, exact_i, exact_d)}
        if nn.method == "lsh":
            values.update(method.last_stats)
        if trial < nn.rss_trials:
            from vqe.nn.memory import measure_build_rss

            rss = measure_build_rss(nn.method, sites, params=params,
                                    forked=nn.protocol == "min")
            values.update(rss_bytes=rss["rss_bytes"], peak_rss_bytes=rss["peak_rss_bytes"])
        return frame([_row(nn, ts, trial, **values)])
    except ImportError as err:  # the grid index's module is missing or mid-edit
        return frame([_row(nn, ts, trial, status="unavailable", message=f"ImportError: {err}")])
    except (MemoryError, RuntimeError, ValueError) as err:
        return frame([_row(nn, ts, trial, status="error", message=f"{type(err).__name__}: {err}")])


# Numeric columns that run_trial hands to the records as ``extra.<name>`` (one "episode").
EXTRA_COLUMNS = ("build_s", "query_s", "bytes", "recall", "index_agree", "fallback_frac",
                 "candidates", "rss_bytes", "peak_rss_bytes", "n_queries", "repeats")


def nn_reads(cfg) -> list[str]:
    """The keys a benchmark point reads (vqe.reads): every ``nn.*`` field and ``seed``."""
    return [f"nn.{f.name}" for f in fields(NNConfig)] + ["seed"]


@declares(nn_reads)
def run_trial(cfg, trial: int):
    """The sweep driver's door (``hydra.launcher.trial_fn: vqe.nn.bench:run_trial``): the row
    of :func:`run_point` as a one-episode TrialResult. Episode columns: rewards = wall_hits = 0,
    n_states = n_sites, store_bytes = bytes, seconds = build_s + query_s * n_queries; every
    numeric column of the row is in ``extra`` (records: ``extra.<name>``); method, arrangement
    and the rest are the point's ``nn.*`` parameter columns. The snapshot is empty (no Q rows).
    A row whose status is not ok raises RuntimeError with its message (recorded as failed)."""
    from vqe.result import Snapshot, TrialResult

    row = run_point(cfg, trial).iloc[0]
    if row.status != "ok":
        raise RuntimeError(f"ch3_nn {row.method} {row.status}: {row.message}")
    dims = int(row.dims)
    episodes = {
        "episode": np.array([0], dtype=np.int32),
        "rewards": np.array([0], dtype=np.int64),
        "wall_hits": np.array([0], dtype=np.int64),
        "n_states": np.array([row.n_sites], dtype=np.int64),
        "store_bytes": np.array([row.bytes], dtype=np.int64),
        "seconds": np.array([row.build_s + row.query_s * row.n_queries], dtype=np.float64),
    }
    extra = {c: np.array([row[c]], dtype=COLUMNS[c]) for c in EXTRA_COLUMNS}
    empty = Snapshot(sites=np.zeros((0, dims)), q=np.zeros((0, 1)),
                     visits=np.zeros(0, dtype=np.int64), origin=np.zeros(0, dtype=np.int8),
                     stage=np.zeros(0, dtype=np.int16), obs_low=np.zeros(dims),
                     obs_high=np.ones(dims))
    return TrialResult(trial=trial, seed=int(row.seed), episodes=episodes, snapshot=empty,
                       extra=extra)


def _accuracy(sites, queries, got, exact_i, exact_d) -> dict:
    """recall (exact nearest distance reached) and index_agree against brute force."""
    valid = got >= 0
    d = np.full(got.shape[0], np.inf)
    if valid.any():
        diff = queries[valid] - sites[got[valid]]
        acc = np.zeros(int(valid.sum()))
        for k in range(sites.shape[1]):  # canonical summation order, as the kernels
            acc += diff[:, k] * diff[:, k]
        d[valid] = acc
    return {"recall": float(np.mean(d == exact_d)), "index_agree": float(np.mean(got == exact_i))}


def table(methods: Iterable[str], arrangements: Iterable[str], n_sites: Iterable[int],
          dims: Iterable[int], seed: int = 0, trials: int = 1, **nn_overrides) -> pd.DataFrame:
    """The benchmark over a grid (every combination), as one tidy DataFrame with COLUMNS.

    Site sets are generated once per (arrangement, n_sites, dims, trial) and shared by all
    methods. ``nn_overrides`` set other NNConfig fields (queries=..., repeats=..., ...)."""
    base = NNConfig(**nn_overrides)
    rows = []
    for arr in arrangements:
        for n in n_sites:
            for d in dims:
                for t in range(trials):
                    for m in methods:
                        nn = replace(base, method=m, arrangement=arr, n_sites=int(n), dims=int(d))
                        rows.append(run_point({"nn": nn, "seed": seed}, trial=t))
    return pd.concat(rows, ignore_index=True) if rows else frame([])


def _main() -> None:
    import argparse

    p = argparse.ArgumentParser(description="chapter 3 nearest-site benchmark (tiny by default)")
    p.add_argument("--methods", default="brute,kdtree,grid,lsh")
    p.add_argument("--arrangements", default="lattice,rotated,jittered,radius,uniform")
    p.add_argument("--n-sites", default="100,1000")
    p.add_argument("--dims", default="2,8")
    p.add_argument("--queries", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--rss", action="store_true", help="also measure RSS in a child process")
    p.add_argument("--out", default="", help="write CSV here (default: print)")
    a = p.parse_args()
    split = lambda s: [x for x in s.split(",") if x]  # noqa: E731
    df = table(split(a.methods), split(a.arrangements), [int(x) for x in split(a.n_sites)],
               [int(x) for x in split(a.dims)], queries=a.queries, repeats=a.repeats,
               rss_trials=int(a.rss))
    if a.out:
        df.to_csv(a.out, index=False)
    else:
        with pd.option_context("display.width", 200, "display.max_columns", 30):
            print(df.drop(columns=["message"]))


if __name__ == "__main__":
    _main()
