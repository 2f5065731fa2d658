"""Run keys of rule 2 (vqe.records.keys): what enters a key, what does not, no collisions.

(a) a field added to the schema with a default leaves the keys of thesis points unchanged;
(b) configurations that differ only in a key the trial does not read share a key;
(c) points of every thesis experiment that differ in a read key never share one;
the schema defaults are pinned (a changed default would silently keep old keys); the budget
label rule; and an override no point reads is refused before anything runs.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import pytest
from test_configs import EXPERIMENTS, sweep_points
from test_reads import changed

import vqe.reads as reads
from vqe.budgets import CUSTOM, budget_label
from vqe.config import RunConfig
from vqe.records.keys import KEY_VERSION, default_params, key_params, run_key

# The schema defaults under which keys of rule KEY_VERSION were made. A key at its default is
# left out of run_key, so a record made at the old default would be taken for the new one.
PINNED_DEFAULTS = {
    "budget.episodes": 20, "budget.name": "thesis", "budget.turns": 100000,
    "env.action_angle": 0.0, "env.arena": 100.0, "env.bait_half": 5.0, "env.goal_reward": 1.0,
    "env.moving": False, "env.moving_period": 10000, "env.moving_radius": 50.0, "env.n_actions": 4,
    "env.n_baits": 1, "env.name": "model2", "env.random_step": False, "env.reward_radius": 5.0,
    "env.step": 5.0, "env.step_max": 5.0, "env.step_min": 2.0, "env.terminal": False,
    "env.turn_angle": 30.0, "env.wall_reward": -1.0, "experiment": "adhoc", "learner.alpha": 0.1,
    "learner.epsilon": 0.3, "learner.gamma": 0.9, "learner.policy": "egreedy",
    "learner.q_init": 0.01, "learner.temperature": 0.1, "nn.angle": 30.0, "nn.ann_eps": 1.0,
    "nn.arrangement": "uniform", "nn.dims": 2, "nn.grid_cell": 0.0, "nn.jitter": 0.25,
    "nn.leafsize": 16, "nn.lsh_fallback": "brute", "nn.lsh_hashes": 8, "nn.lsh_tables": 16,
    "nn.lsh_width": 4.0, "nn.method": "brute", "nn.n_sites": 1000, "nn.queries": 1000,
    "nn.protocol": "median", "nn.query_kind": "uniform", "nn.radius_scale": 0.5,
    "nn.repeats": 5, "nn.rss_trials": 0,
    "nn.step_ratio": 0.5, "nn.time_budget": 0.0, "seed": 0, "store.adapt.blocks": 30,
    "store.adapt.chunk": 1000, "store.adapt.first_scope": "final", "store.adapt.lbg_max_iter": 100,
    "store.adapt.lbg_spread": 0.04, "store.adapt.lbg_step": 1.0, "store.adapt.lbg_threshold": 0.1,
    "store.adapt.magnification": 3.0, "store.adapt.merge_every": 10000,
    "store.adapt.merge_min_added": 300, "store.adapt.merge_stable_turns": 10000,
    "store.adapt.merge_target": 169, "store.adapt.next_filter": "reference",
    "store.adapt.next_scope": "path", "store.adapt.probe": 4096, "store.adapt.ratio": 0.8,
    "store.adapt.ratio_by_actions": "{}", "store.adapt.stv_batch": 1000,
    "store.adapt.stv_point": "mid", "store.adapt.target": 196, "store.adapt.temp_n": 10,
    "store.angle": 0.0, "store.arrangement": "lattice", "store.memory_budget": 4294967296,
    "store.n": 10, "store.name": "lattice", "store.noise": 0.0, "store.radius": 0.045,
}
SAMPLE = ["ch2_qblock", "ch4_radius", "ch5_m1_noise", "ch6_m1_addition", "ch6_m2_addition",
          "ch7_integration"]


def test_the_pinned_defaults_are_the_schema_defaults():
    now = default_params(RunConfig())
    for key, old in PINNED_DEFAULTS.items():
        assert key in now, (f"{key} left the schema: records keyed with it are read as if it "
                            f"never existed; bump KEY_VERSION and migrate (vqe.records.migrate)")
        assert now[key] == old and type(now[key]) is type(old), (
            f"the default of {key} changed from {old!r} to {now[key]!r}: a run key leaves a "
            f"default out, so records made at {old!r} would now be reused as {now[key]!r}. "
            f"Bump KEY_VERSION (vqe/records/keys.py, now {KEY_VERSION}), teach "
            f"vqe.records.migrate the old rule, then update PINNED_DEFAULTS here")


def with_new_field(cfg: RunConfig, group: str) -> RunConfig:
    """``cfg`` whose ``group`` is a dynamically made subclass with one more defaulted field."""
    old = getattr(cfg, group)
    cls = dataclasses.make_dataclass(f"Wider{type(old).__name__}",
                                     [("new_feature", float, dataclasses.field(default=2.5))],
                                     bases=(type(old),))
    values = {f.name: getattr(old, f.name) for f in dataclasses.fields(old)}
    return dataclasses.replace(cfg, **{group: cls(**values)})


@pytest.mark.parametrize("group", ["env", "store", "learner", "budget", "nn"])
def test_a_new_defaulted_field_leaves_thesis_keys_unchanged(group, monkeypatch):
    points = [p for e in SAMPLE for p in sweep_points(f"+experiment={e}")]
    declared = reads.read_keys
    monkeypatch.setattr(reads, "read_keys", lambda cfg, fn=None: declared(cfg, fn) | {
        f"{group}.new_feature"})  # read by every trial: at its default it still stays out
    import vqe.records.keys as keys

    monkeypatch.setattr(keys, "read_keys", reads.read_keys)
    for p in points:
        wider = with_new_field(p.cfg, group)
        assert getattr(wider, group).new_feature == 2.5
        assert run_key(wider) == p.run_key
        assert run_key(wider, "test_keys:no_such_trial") == run_key(p.cfg, "test:none")
        getattr(wider, group).new_feature = 3.0
        assert run_key(wider) != p.run_key  # read and not at its default: it counts


@pytest.mark.parametrize(("store", "key", "value"), [
    ("lattice", "store.angle", 35.0), ("lattice", "nn.method", "kdtree"),
    ("qblock", "store.adapt.blocks", 3), ("vqe", "env.n_baits", 4),
    ("addition", "store.n", 13), ("integration", "store.adapt.target", 5),
    ("radius", "learner.temperature", 2.0), ("vqe", "launcher.n_jobs", 1),
    ("vqe", "trials", 3), ("vqe", "results_dir", "/elsewhere"), ("vqe", "mlflow_uri", "x"),
    ("vqe", "budgets", {"thesis": {"episodes": 1}}),
])
def test_configs_that_differ_only_in_an_unread_key_share_one_key(store, key, value):
    a = RunConfig()
    a.store.name = store
    assert run_key(a) == run_key(changed(a, key, value))


def test_read_keys_count_and_defaults_stay_out():
    a = RunConfig()
    assert key_params(a, reads.read_keys(a)) == {}  # every default: the empty key
    a.store.angle, a.store.n = 5, 12  # an int in a float field is that float
    b = RunConfig()
    b.store.angle, b.store.n = 5.0, 12
    assert run_key(a) == run_key(b) and key_params(b, reads.read_keys(b)) == {"store.n": 12}
    for change in (lambda c: setattr(c.store, "n", 11), lambda c: setattr(c, "seed", 1),
                   lambda c: setattr(c.budget, "name", "quick"),
                   lambda c: setattr(c.budget, "turns", 99),
                   lambda c: setattr(c.learner, "epsilon", 0.2),
                   lambda c: setattr(c, "experiment", "other"),
                   lambda c: setattr(c.store, "name", "qblock")):
        c = RunConfig()
        change(c)
        assert run_key(c) != run_key(RunConfig())


def test_run_key_is_the_same_in_another_process():
    code = ("from vqe.config import RunConfig; from vqe.records.keys import run_key; "
            "c = RunConfig(); c.store.name = 'vqe'; c.store.angle = 22.5; print(run_key(c))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "PYTHONHASHSEED": "123"})
    c = RunConfig()
    c.store.name, c.store.angle = "vqe", 22.5
    assert out.stdout.strip() == run_key(c) and len(run_key(c)) == 16


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPERIMENTS)
def test_points_that_differ_in_a_read_key_have_distinct_keys(name):
    for budget in ("full" if name.startswith("beyond_") else "thesis", "quick"):
        by_key: dict[str, dict] = {}
        points = sweep_points(f"+experiment={name}", f"budget={budget}")
        for p in points:
            seen = by_key.setdefault(p.run_key, p.params)
            assert seen == p.params, (p.run_key, set(seen.items()) ^ set(p.params.items()))
        if name.startswith("beyond_"):  # the grid repeats a point only in a key its store
            # does not read: store.n for an adaptive store, store.adapt.grouping for a fixed one
            for p in points:
                unread = ("store.n" if p.cfg.store.name in ("addition", "integration")
                          else "store.adapt.grouping")
                twins = [q for q in points if q.run_key == p.run_key]
                assert all(strip(q, unread) == strip(p, unread) for q in twins), p.run_key
        else:
            assert len(by_key) == len(points)  # and no two jobs of the grid are one point


def strip(point, key: str) -> tuple:
    """A point's job overrides without ``key``'s."""
    return tuple(o for o in point.overrides if not o.startswith(f"{key}="))


def test_budget_label_is_custom_when_the_sizes_were_overridden():
    (p,) = sweep_points("+experiment=ch4_lattice", "store.n=10")
    assert p.cfg.budget.name == "thesis"
    for extra in (["budget.turns=500"], ["budget.episodes=3"], ["budgets.thesis.turns=500"],
                  ["budget=quick", "budget.turns=77"]):
        (q,) = sweep_points("+experiment=ch4_lattice", "store.n=10", *extra)
        assert q.cfg.budget.name == CUSTOM, extra
        assert q.run_key != p.run_key
    (q,) = sweep_points("+experiment=ch4_lattice", "store.n=10", "budget=quick", "trials=1")
    assert q.cfg.budget.name == "quick"  # trials are rows of a point, not its budget
    (q,) = sweep_points("+experiment=ch4_lattice", "store.n=10", "budget.turns=100000")
    assert q.cfg.budget.name == "thesis"  # the row's own value
    cfg = RunConfig()
    cfg.budget.turns = 5
    assert budget_label(cfg) == "thesis"  # no budgets rows (Python API): the label stands
    cfg.budgets = {"thesis": {"episodes": 20, "turns": 100000}}
    assert budget_label(cfg) == CUSTOM
