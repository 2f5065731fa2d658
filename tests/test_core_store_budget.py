"""Every store against ``store.memory_budget`` (issue 14, item 5): the byte arithmetic is what
the stores allocate, a fixed size over budget is refused at composition, a growing store refuses
its growth step (a ``refused`` trial) before allocating. Nothing here allocates more than a few
megabytes: the large cases are arithmetic."""

from __future__ import annotations

import functools
import tracemalloc

import numpy as np
import pytest

import vqe.trial
from vqe.adapt.runner import make_controller
from vqe.config import AdaptConfig, BudgetConfig, ConfigError, EnvConfig, RunConfig, StoreConfig
from vqe.records.schema import STATUS_REFUSED
from vqe.seeding import setup_rng
from vqe.stores import MemoryBudgetError, qblock_store, radius_store, store_nbytes
from vqe.stores.build import _compacted_slots, grow, grown_nbytes
from vqe.stores.memory import sites_bytes, trace_bytes, votes_bytes
from vqe.sweep.work import execute
from vqe.trial import TrialRunner, build_store
from vqe.validation import store_parts, validate
from vqe.worlds.spec import make_world, obs_dim


def env(name: str, n_baits: int = 1) -> EnvConfig:
    return EnvConfig(name=name, n_actions=4 if name == "model2" else 3, n_baits=n_baits)


def run_cfg(world: EnvConfig, store: str, **store_kw) -> RunConfig:
    adapt = store_kw.pop("adapt", AdaptConfig())
    return RunConfig(env=world, store=StoreConfig(name=store, adapt=adapt, **store_kw),
                     budget=BudgetConfig(episodes=2, turns=3000))


@pytest.mark.parametrize("name, n_baits", [("model1", 1), ("model2", 1), ("baitworld", 1),
                                           ("baitworld", 2), ("baitworld", 3)])
def test_obs_dim_is_the_worlds_dimension(name, n_baits):
    world = env(name, n_baits)
    assert obs_dim(world) == make_world(world, setup_rng(0)).dim


FIXED_SETS = [  # (world, store keys): lattices, rotated, jittered, random; 2, 4 and 6 dimensions
    (env("model2"), dict(n=30)), (env("model2"), dict(n=30, angle=30.0)),
    (env("model2"), dict(n=30, noise=3.0)), (env("model2"), dict(n=30, arrangement="random")),
    (env("model2"), dict(n=1)), (env("model1"), dict(n=20)),
    (env("baitworld", 2), dict(n=6)), (env("baitworld", 2), dict(n=6, noise=0.02)),
    (env("baitworld", 2), dict(n=6, arrangement="random")), (env("baitworld", 3), dict(n=4)),
]


@pytest.mark.parametrize("world, keys", FIXED_SETS, ids=[f"{w.name}{w.n_baits}-{k}"
                                                          for w, k in FIXED_SETS])
def test_sites_bytes_bound_what_a_fixed_set_holds(world, keys):
    """The composition-time estimate is at least the bytes the built set holds, and not more
    than four times them (measured: 1.4 to 3.1)."""
    cfg = run_cfg(world, "vqe", **keys)
    setup = setup_rng(3)
    w = make_world(world, setup)
    st = build_store(cfg, w, setup)
    count = int(st.count[0])
    assert count == keys["n"] ** w.dim
    estimate = sites_bytes(count, w.dim, w.n_actions)
    assert store_nbytes(st) <= estimate <= 4 * store_nbytes(st)
    assert store_parts(cfg) == [(estimate, f"{count} sites (store.n={keys['n']} per dimension, "
                                           f"{w.dim} dimensions)")]


def test_block_votes_and_trace_bytes_are_what_the_addition_method_allocates():
    cfg = run_cfg(env("model2"), "addition", adapt=AdaptConfig(blocks=12, chunk=700))
    runner = TrialRunner(cfg, 0)
    run = make_controller(runner)
    votes, pipe = run.addition.votes, run.addition.pipe
    held = votes.count.nbytes + votes.crossed.nbytes + votes.sums.nbytes + votes._tmp.nbytes
    assert held + pipe._tmp.nbytes == votes_bytes(12, 2, 4) == 12**2 * 4 * (16 + 3 * 8 * 2)
    assert sum(a.nbytes for a in run.trace) == trace_bytes(700, 2) == 700 * (16 * 2 + 17)


def test_lbg_grouping_allocates_no_block_votes():
    """Model I and the bait world group by LBG: no blocks^D x actions votes (in the 6-D bait
    world with the default 30 blocks they were 2.2e9 groups, 16 GiB of np.full)."""
    cfg = run_cfg(env("baitworld", 3), "addition", adapt=AdaptConfig(temp_n=3, blocks=10))
    runner = TrialRunner(cfg, 0)
    tracemalloc.start()
    try:
        run = make_controller(runner)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert run.addition.votes is None and run.addition.pipe.votes is None
    assert peak < 20 * 2**20  # 10^6 x 3 groups of votes would be 480 MB
    assert [text for _, text in store_parts(cfg)] == [
        "up to 729 sites (store.adapt.temp_n=3 per dimension in 6 dimensions, "
        "store.adapt.target=196)", "a trace of store.adapt.chunk=1000 turns"]


def _growth_log(monkeypatch, store: str, world: EnvConfig, **keys):
    """Run a trial whose growing store starts with room for 4 rows; log every growth step's
    predictions (bytes, compacted list slots) and what the grown store holds (read at once:
    the turns after it fill its lists)."""
    log = []
    real_grow = grow

    def logged(st, memory_budget=None):
        predicted = (grown_nbytes(st), _compacted_slots(st.fill))
        new = real_grow(st, memory_budget)
        log.append((predicted, (store_nbytes(new), int(new.cstart[-1]))))
        return new

    small = {"radius": ("radius_store", radius_store), "qblock": ("qblock_store", qblock_store)}
    name, builder = small[store]
    monkeypatch.setattr(vqe.trial, name, functools.partial(builder, capacity=4))
    monkeypatch.setattr(vqe.trial, "grow", logged)
    TrialRunner(run_cfg(world, store, **keys), 0).run(6000)
    return log


@pytest.mark.parametrize("store, keys", [("radius", dict(radius=0.05)), ("qblock", dict(n=10))])
def test_grown_nbytes_is_what_grow_allocates(monkeypatch, store, keys):
    log = _growth_log(monkeypatch, store, env("baitworld", 2), **keys)
    assert len(log) >= 6  # 4 rows doubled past 256
    for (predicted, slots), (held, used) in log:
        assert held == predicted
        if store == "radius":  # the numpy count of compacted slots is the compiled compaction's
            assert used == slots


def test_grow_refuses_before_allocating_above_the_budget():
    st = qblock_store(10, np.zeros(2), np.ones(2), 3, 0.5, capacity=4)
    st.count[0] = 3  # one row free: the next turn may need two
    need = grown_nbytes(st)
    with pytest.raises(MemoryBudgetError) as err:
        grow(st, need - 1)
    assert err.value.needed_bytes == need and err.value.budget == need - 1
    msg = str(err.value)
    assert "\n" not in msg and f"({need} bytes) to grow to 8 rows" in msg
    assert f"store.memory_budget={need - 1} bytes" in msg
    assert st.q.shape[0] == 4  # untouched
    assert store_nbytes(grow(st, need)) == need


def test_a_growing_store_over_budget_is_a_refused_trial_and_the_same_each_time(monkeypatch):
    """Composition accepts a growing store (its size depends on the run); the trial refuses
    its growth step, and the driver records that as ``refused``, a deterministic result."""
    monkeypatch.setattr(vqe.trial, "radius_store", functools.partial(radius_store, capacity=4))
    cfg = run_cfg(env("baitworld", 2), "radius", radius=0.05)
    start = store_nbytes(TrialRunner(cfg, 0).store)
    cfg.store.memory_budget = start + 2000  # room for a few doublings, not for 3000 turns
    validate(cfg)
    outcomes = [execute(vqe.trial.run_trial, cfg, 0) for _ in range(2)]
    assert [o.status for o in outcomes] == [STATUS_REFUSED] * 2
    assert outcomes[0].message == outcomes[1].message
    assert "MemoryBudgetError: store=radius needs" in outcomes[0].message
    assert f"store.memory_budget={start + 2000} bytes" in outcomes[0].message


def test_a_vqe_set_over_budget_is_refused_at_composition_with_the_bytes():
    cfg = run_cfg(env("model2"), "vqe", n=30000)
    need = sites_bytes(30000**2, 2, 4)
    assert need == 30000**2 * (8 * 2 * 5 + 8 * 4 + 11) + 8 * (2**22 + 1) + 8 * 32 * 30000**2
    with pytest.raises(ConfigError) as err:
        validate(cfg)
    msg = str(err.value)
    assert not isinstance(err.value, MemoryBudgetError)  # a mistake, not a recorded result
    assert msg.startswith(f"store=vqe needs 318 GiB ({need} bytes) for 900000000 sites "
                          "(store.n=30000 per dimension, 2 dimensions), over "
                          "store.memory_budget=4294967296 bytes (4 GiB)")
    cfg.store.memory_budget = need  # exactly enough
    validate(cfg)
    cfg.store.memory_budget = need - 1
    with pytest.raises(ConfigError, match="store.memory_budget"):
        validate(cfg)


@pytest.mark.parametrize("world, keys, key", [
    (env("baitworld", 4), dict(), "store.adapt.temp_n=10"),  # 10^8 temporary sites
    (env("model2"), dict(blocks=100_000), "store.adapt.blocks=100000"),  # 4e10 vote groups
    (env("model2"), dict(chunk=10**9), "store.adapt.chunk=1000000000"),  # the trace
])
def test_the_adaptive_stores_over_budget_are_refused_at_composition(world, keys, key):
    cfg = run_cfg(world, "integration", adapt=AdaptConfig(**keys))
    with pytest.raises(ConfigError) as err:
        validate(cfg)
    msg = str(err.value)
    assert msg.startswith("store=integration needs ") and key in msg, msg
    assert "store.memory_budget=4294967296 bytes" in msg
    need = sum(b for b, _ in store_parts(cfg))
    assert f"({need} bytes)" in msg and need > 4 * 2**30
