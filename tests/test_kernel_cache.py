"""Compiled code and its cache (vqe.kernels.cache, vqe.kernels.turns): every specialisation is
its own cache entry, checks what it was compiled for, is served right from a cache filled by
another process in another order, and is never stale or half-written."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from vqe.config import BudgetConfig, EnvConfig, RunConfig, StoreConfig
from vqe.kernels import cache
from vqe.kernels.stores import KIND_LATTICE, KIND_SITES
from vqe.kernels.turns import (
    LOOPS,
    WORLD_BAITVIEW,
    WORLD_BUGPOS,
    loop_name,
)
from vqe.trial import TrialRunner

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def test_every_specialisation_has_its_own_name():
    names = [loop.py_func.__qualname__ for loop in LOOPS.values()]
    assert names == [loop_name(*key) for key in LOOPS]
    assert len(set(names)) == len(LOOPS) == 12
    assert all("<locals>" not in n for n in names)


def _arrays(cfg: RunConfig):
    runner = TrialRunner(cfg, 0)
    w = runner.world
    return runner, (w.params, w.geo, runner.learner, runner.store,
                    runner.state(np.zeros(2, dtype=np.int64)), runner._no_trace)


def _cfg(world, store, n_actions=3, n_baits=1):
    return RunConfig(env=EnvConfig(name=world, n_actions=n_actions, n_baits=n_baits),
                     store=StoreConfig(name=store, n=4),
                     budget=BudgetConfig(episodes=1, turns=10))


@pytest.mark.parametrize("cfg, key, message", [
    (_cfg("model2", "vqe", 3), (WORLD_BUGPOS, KIND_SITES, 2, 4), "number of actions"),
    (_cfg("model2", "vqe", 4), (WORLD_BUGPOS, KIND_LATTICE, 2, 4), "store kind"),
    (_cfg("baitworld", "vqe", n_baits=2), (WORLD_BAITVIEW, KIND_SITES, 2, 3),
     "observation dimensions"),
    (_cfg("model1", "vqe"), (WORLD_BUGPOS, KIND_SITES, 0, 0), "world"),
], ids=["actions", "kind", "dimensions", "world"])
def test_a_loop_refuses_arguments_of_another_specialisation(cfg, key, message):
    """A mix-up of store kind, dimensions or actions is a ValueError on entry; another
    world's Params does not compile for the loop (numba's typing error names the field the
    loop's world reads)."""
    runner, args = _arrays(cfg)
    before = runner.store.q.copy()
    if message == "world":
        with pytest.raises(numba.core.errors.TypingError, match="reward_radius"):
            LOOPS[key](5, *args)
    else:
        with pytest.raises(ValueError, match=message):
            LOOPS[key](5, *args)
    assert np.array_equal(runner.store.q, before)  # refused before the first turn


def _env(cache_base: Path) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_base), PYTHONPATH=str(REPO))
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


def _probe(cache_base: Path, order_seed: int, which: str, out: Path) -> dict:
    subprocess.run([sys.executable, str(HERE / "cache_probe.py"), str(order_seed), str(out),
                    which], cwd=REPO, env=_env(cache_base), check=True, timeout=1800)
    return json.loads(out.read_text())


@pytest.mark.slow
def test_a_warm_cache_serves_every_specialisation_in_any_order(tmp_path):
    """Two processes share this session's numba cache (``$NUMBA_CACHE_DIR``: under `make
    test` after `make demo`, as CI runs them, the one the demo's workers and the earlier tests
    filled, each in its own order; on a cold cache the first process fills it). The first runs
    the fixed stores in one order, the second every case in another (the adaptive ones run
    the chunk loop, which links the VQE-set loops). Each case is checked inside each process
    against the plain-Python twin (fixed stores) or the reference controller, whose kernel
    calls go straight to the turn loops (adaptive stores), and both processes' records agree
    byte for byte."""
    base = Path(numba.config.CACHE_DIR).parent  # the digest directory is the children's too
    first = _probe(base, 0, "fixed", tmp_path / "first.json")
    second = _probe(base, 11, "all", tmp_path / "second.json")
    assert first["errors"] == {} and second["errors"] == {}
    assert first["order"] != second["order"][: len(first["order"])]
    for case, digest in first["digests"].items():
        assert second["digests"][case] == digest, case
    assert second["ran"] == second["loops"]  # every specialisation was called directly
    index_files = [p.name for p in Path(numba.config.CACHE_DIR).rglob("*.nbi")]
    for key in LOOPS:  # one index file (one cache entry family) per specialisation
        assert sum(f".{loop_name(*key)}-" in name for name in index_files) == 1, key


_RACE_MODULE = """
from numba import njit

@njit(cache=True)
def double(x):
    return x * 2
"""

# A writer compiles one signature of race_module.double into the cache. Its index write waits
# (up to 3 s) until the other writer has reached its own: without serialization both would
# have read the same (empty) index and picked the same data file.
_RACE_WRITER = """
import os, sys, time
import vqe.kernels.cache  # configures numba's cache for vqe (and serializes its I/O)
import numba
from numba.core import caching
numba.config.CACHE_DIR = sys.argv[3]
barrier, me = sys.argv[1], sys.argv[2]
other = "float" if me == "int" else "int"
save_index = caching.IndexDataCacheFile._save_index
def slow_save_index(self, overloads):
    open(os.path.join(barrier, me), "w").close()
    deadline = time.time() + 3.0
    while not os.path.exists(os.path.join(barrier, other)) and time.time() < deadline:
        time.sleep(0.01)
    save_index(self, overloads)
caching.IndexDataCacheFile._save_index = slow_save_index
import race_module
print(race_module.double(3 if me == "int" else 1.5))
"""

_RACE_READER = """
import sys
import vqe.kernels.cache
import numba
numba.config.CACHE_DIR = sys.argv[1]
import race_module
a, b = race_module.double(3), race_module.double(1.5)
hits = sum(race_module.double.stats.cache_hits.values())
print(repr(a), type(a).__name__, repr(b), type(b).__name__, hits)
"""


def test_two_writers_of_one_function_keep_index_and_data_together(tmp_path):
    (tmp_path / "race_module.py").write_text(_RACE_MODULE)
    for name, text in (("writer.py", _RACE_WRITER), ("reader.py", _RACE_READER)):
        (tmp_path / name).write_text(textwrap.dedent(text))
    barrier = tmp_path / "barrier"
    barrier.mkdir()
    store = tmp_path / "numba"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(REPO)]))
    writers = [subprocess.Popen([sys.executable, str(tmp_path / "writer.py"), str(barrier), me,
                                 str(store)], env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                                text=True) for me in ("int", "float")]
    outs = [w.communicate(timeout=120)[0].split() for w in writers]
    assert [w.returncode for w in writers] == [0, 0]
    assert outs == [["6"], ["3.0"]]
    data_files = sorted(p.name for p in store.rglob("*.nbc"))
    assert len(data_files) == 2, data_files  # one data file per signature
    read = subprocess.run([sys.executable, str(tmp_path / "reader.py"), str(store)], env=env,
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert read.returncode == 0, read.stderr
    assert read.stdout.split() == ["6", "int", "3.0", "float", "2"]  # both from the cache


def test_serialization_is_in_place():
    from numba.core.caching import IndexDataCacheFile

    assert cache.serialize_cache_io()
    assert IndexDataCacheFile.save.vqe_serialized and IndexDataCacheFile.load.vqe_serialized


def _copy_package(tmp_path: Path) -> Path:
    root = tmp_path / "vqe"
    shutil.copytree(cache.PACKAGE_ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _edit(path: Path) -> None:
    path.write_text(path.read_text() + "\n# an edit\n")


def test_the_cache_directory_follows_every_compiled_source(tmp_path):
    root = _copy_package(tmp_path)
    sources = {p.relative_to(root).as_posix() for p in cache.compiled_sources(root)}
    uses_numba = {p.relative_to(root).as_posix() for p in root.rglob("*.py")
                  if "from numba" in p.read_text() or "import numba" in p.read_text()}
    assert uses_numba <= sources
    # the modules whose values compiled code reads are in: the adaptive methods' compiled
    # passes (one module per concept) and chunk loop, the turn loop's helpers, the store
    # builders, the STV code
    compiled = {f"adapt/compiled/{m}.py" for m in ("stv_pipe", "block_votes", "lbg_passes",
                                                    "merge_scans", "chunk_loop")}
    assert compiled | {"adapt/stv.py", "kernels/index.py", "kernels/polar.py",
                       "kernels/turns.py", "stores/index.py"} <= sources
    digest = cache.source_digest(root)
    for module in ("adapt/stv.py", *sorted(compiled), "kernels/polar.py", "stores/index.py"):
        _edit(root / module)
        changed = cache.source_digest(root)
        assert changed != digest, module
        digest = changed
    for module in ("sweep/driver.py", "records/parquet.py"):  # no compiled code depends on these
        assert module not in sources
        _edit(root / module)
        assert cache.source_digest(root) == digest, module


def test_the_cache_directory_follows_numba_s_version(tmp_path, monkeypatch):
    root = _copy_package(tmp_path)
    digest = cache.source_digest(root)
    monkeypatch.setattr(cache.numba, "__version__", "0.0.0")
    assert cache.source_digest(root) != digest
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "base"))
    assert cache.cache_dir(root) == str(tmp_path / "base" / cache.source_digest(root))
