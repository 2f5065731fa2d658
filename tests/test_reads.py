"""vqe.reads declares a superset of what a trial reads (issue 14 item 2).

A tracer on the config dataclasses records every field a tiny trial reads (outside the range
checks), for every (world, store, policy) and both world switches; every traced key must be
declared. Two functions pack fields into the compiled loop's vectors whatever the loop then
uses (world_parameters, learner_parameters): a packed key that is not declared is proven
unused instead, by perturbing it and getting the same bytes. Then a few declared-unread keys by
hand, the benchmark trial's declaration, and the fallback for an undeclared trial function.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import sys

import numpy as np
import pytest

import vqe.validation
from vqe import config as C
from vqe.config import POLICIES, STORES, WORLDS, RunConfig
from vqe.reads import RECORD_KEYS, every_key, read_keys, readers, trial_reads
from vqe.records.snapshots import npz_bytes
from vqe.trial import run_trial

PREFIX = {C.RunConfig: "", C.EnvConfig: "env.", C.StoreConfig: "store.",
          C.AdaptConfig: "store.adapt.", C.LearnerConfig: "learner.", C.BudgetConfig: "budget.",
          C.LauncherConfig: "launcher.", C.NNConfig: "nn."}
# Range checks (every function of vqe.validation) and dataclass machinery read every field
# without using it: not traced.
CHECKS = {"replace", "_replace", "asdict", "_asdict_inner", "__repr__", "__eq__"}
CHECK_FILES = {vqe.validation.__file__}
PACKERS = {"world_parameters", "learner_parameters"}  # fill the loop's wp / lp vectors
# A valid other value of each key a packer may read without the trial using it.
PERTURBED = {"env.turn_angle": 45.0, "env.bait_half": 7.0, "env.random_step": True,
             "env.step_min": 1.0, "env.step_max": 4.0, "env.moving_radius": 30.0,
             "env.moving_period": 777, "env.reward_radius": 9.0, "env.terminal": True,
             "learner.epsilon": 0.6, "learner.temperature": 0.7}


class Tracer:
    """Records ``{dotted key}`` read from any instance of a config dataclass: reads are traced
    by class, so copies made by dataclasses.replace count too, except for the fields the copy
    was given (``replace(adapt, target=merge_min_added)``: values the trial derived from reads
    already traced, not the configuration's own)."""

    def __init__(self) -> None:
        self.reads: set[str] = set()
        self.packed: set[str] = set()
        self._given: dict[int, tuple[object, set[str]]] = {}  # id(copy): (copy, fields)

    def __enter__(self) -> Tracer:
        tracer = self
        names = {cls: {f.name for f in dataclasses.fields(cls)} for cls in PREFIX}
        self._replace = replace = dataclasses.replace

        def traced_replace(obj, /, **changes):
            new = replace(obj, **changes)
            tracer._given[id(new)] = (new, set(changes))
            return new

        def get(obj, name):
            value = object.__getattribute__(obj, name)
            cls = type(obj)
            if name in names.get(cls, ()) and not dataclasses.is_dataclass(value):
                given = tracer._given.get(id(obj))
                code = sys._getframe(1).f_code
                where = code.co_name
                if given is not None and given[0] is obj and name in given[1]:
                    pass
                elif where in PACKERS:
                    tracer.packed.add(PREFIX[cls] + name)
                elif where not in CHECKS and code.co_filename not in CHECK_FILES:
                    tracer.reads.add(PREFIX[cls] + name)
            return value

        dataclasses.replace = traced_replace
        for cls in PREFIX:
            cls.__getattribute__ = get
        return self

    def __exit__(self, *exc) -> None:
        dataclasses.replace = self._replace
        for cls in PREFIX:
            del cls.__getattribute__


def tiny(world: str, store: str, policy: str, **env) -> RunConfig:
    """A trial of a few tens of thousands of turns whose adaptive methods reach every phase
    (first stage, next stages, merge rounds) with small batches."""
    cfg = RunConfig()
    cfg.env = C.EnvConfig(name=world, n_actions=4 if world == "model2" else 3,
                          n_baits=2 if world == "baitworld" else 1, **env)
    if world == "model2":
        cfg.env.reward_radius = 25.0  # rewards from the first episode on a 4 x 4 lattice
    cfg.store = C.StoreConfig(name=store, n=5, radius=0.2, adapt=C.AdaptConfig(
        temp_n=4, stv_batch=30, blocks=4, target=24, merge_min_added=24, merge_target=12,
        merge_every=500, merge_stable_turns=500, chunk=100, lbg_max_iter=5))
    cfg.learner.policy = policy
    cfg.budget = C.BudgetConfig(episodes=2, turns=20_000)
    return cfg


def trial_bytes(cfg: RunConfig) -> list[bytes]:
    """Everything a trial returns but the timing column, as bytes."""
    r = run_trial(cfg, 0)
    out = [np.asarray(r.episodes[k]).tobytes() for k in sorted(r.episodes) if k != "seconds"]
    out += [np.asarray(r.extra[k]).tobytes() for k in sorted(r.extra)]
    return out + [npz_bytes(r.snapshot.arrays())]


def changed(cfg: RunConfig, key: str, value) -> RunConfig:
    """A copy of ``cfg`` with the dotted ``key`` set to ``value`` (which must be new)."""
    cfg = copy.deepcopy(cfg)
    *path, name = key.split(".")
    obj = cfg
    for part in path:
        obj = getattr(obj, part)
    assert getattr(obj, name) != value, key
    setattr(obj, name, value)
    return cfg


def perturbed(cfg: RunConfig, keys) -> RunConfig:
    for key in keys:
        cfg = changed(cfg, key, PERTURBED[key])
    return cfg


CASES = [(w, s, p, {}) for w, s, p in itertools.product(WORLDS, STORES, POLICIES)]
CASES += [("model1", "lattice", "egreedy", {"random_step": True}),
          ("model1", "vqe", "softmax", {"moving": True}),
          ("model1", "addition", "egreedy", {"moving": True, "random_step": True}),
          ("baitworld", "qblock", "egreedy", {"random_step": True})]


@pytest.mark.slow
@pytest.mark.parametrize(("world", "store", "policy", "env"), CASES,
                         ids=[f"{w}-{s}-{p}{'-' + '-'.join(e) if e else ''}"
                              for w, s, p, e in CASES])
def test_every_key_a_trial_reads_is_declared(world, store, policy, env):
    cfg = tiny(world, store, policy, **env)
    declared = read_keys(cfg)
    with Tracer() as t:
        want = trial_bytes(cfg)
    assert t.reads, "the tracer saw nothing"
    assert t.reads <= declared, f"read but not declared: {sorted(t.reads - declared)}"
    # the run reached what it was set up for (else the test proves little)
    if store in ("addition", "integration"):
        assert "store.adapt.next_scope" in t.reads, "no stage after the first"
        if world != "model2":
            assert "store.adapt.lbg_step" in t.reads, "no LBG grouping"
    if store == "integration":
        assert "store.adapt.merge_stable_turns" in t.reads, "no merge round"
    unused = t.packed - declared
    assert unused <= set(PERTURBED), f"no perturbation for {sorted(unused - set(PERTURBED))}"
    if unused:  # packed into the loop's vectors but declared unread: the loop must ignore it
        assert trial_bytes(perturbed(cfg, unused)) == want, sorted(unused)


@pytest.mark.parametrize(("world", "store", "policy", "key", "value"), [
    ("model2", "lattice", "egreedy", "store.angle", 30.0),
    ("model2", "lattice", "egreedy", "store.noise", 3.0),
    ("model2", "vqe", "egreedy", "env.n_baits", 3),
    ("model2", "radius", "egreedy", "learner.temperature", 0.5),
    ("model1", "qblock", "softmax", "learner.epsilon", 0.9),
    ("model1", "vqe", "egreedy", "env.reward_radius", 20.0),
    ("model2", "vqe", "egreedy", "env.bait_half", 9.0),
    ("model1", "addition", "egreedy", "store.adapt.blocks", 7),
    ("model1", "addition", "egreedy", "store.adapt.magnification", 9.0),
    ("model2", "addition", "egreedy", "store.adapt.lbg_step", 0.5),
    ("model2", "addition", "egreedy", "store.adapt.merge_every", 300),
    ("model2", "integration", "egreedy", "store.adapt.target", 50),
    ("baitworld", "vqe", "egreedy", "env.moving", True),
])
def test_changing_a_declared_unread_key_changes_no_byte(world, store, policy, key, value):
    cfg = tiny(world, store, policy)
    if store not in ("addition", "integration"):
        cfg.budget.turns = 3000
    assert key not in read_keys(cfg)
    assert trial_bytes(changed(cfg, key, value)) == trial_bytes(cfg)


def test_the_benchmark_trial_reads_what_it_declares():
    from vqe.nn.bench import clear_caches
    from vqe.nn.bench import run_trial as bench_trial

    cfg = RunConfig(experiment="ch3_nn")
    cfg.nn = C.NNConfig(method="lsh", arrangement="jittered", n_sites=50, dims=2, queries=20,
                        repeats=1)
    cfg.budget = C.BudgetConfig(episodes=1, turns=1)
    declared = read_keys(cfg, "vqe.nn.bench:run_trial")
    assert {k for k in declared if not k.startswith("nn.")} == {*RECORD_KEYS}
    clear_caches()
    with Tracer() as t:
        bench_trial(cfg, 0)
    assert {"nn.method", "nn.lsh_tables", "nn.jitter", "seed"} <= t.reads <= declared


def undeclared_trial(cfg, trial):
    return run_trial(cfg, trial)


def test_an_undeclared_trial_function_reads_every_key():
    cfg = RunConfig()
    assert read_keys(cfg, undeclared_trial) == every_key(cfg)
    assert read_keys(cfg, "test_reads:undeclared_trial") == every_key(cfg)
    assert read_keys(cfg, "no_such_module:fn") == every_key(cfg)
    assert {"nn.method", "store.adapt.blocks", "learner.temperature"} <= every_key(cfg)
    assert not {"trials", "results_dir", "launcher.backend", "budgets"} & every_key(cfg)
    assert read_keys(cfg, run_trial) == read_keys(cfg) == trial_reads(cfg) | set(RECORD_KEYS)


def test_read_sets_follow_world_store_policy_and_switches():
    cfg = RunConfig()  # model2, lattice, egreedy
    keys = read_keys(cfg)
    assert {"store.n", "store.memory_budget", "env.n_actions", "learner.epsilon"} <= keys
    assert not {"store.angle", "env.n_baits", "learner.temperature", "env.step_min",
                "store.adapt.temp_n", "nn.method", "env.moving"} & keys
    cfg.env.name, cfg.env.n_actions, cfg.store.name = "model1", 3, "integration"
    keys = read_keys(cfg)
    assert {"env.moving", "env.random_step", "store.adapt.lbg_step", "store.adapt.probe",
            "store.adapt.merge_min_added"} <= keys
    assert not {"store.adapt.target", "store.adapt.blocks", "store.n", "env.n_actions",
                "env.moving_radius", "env.step_max", "store.adapt.magnification"} & keys
    cfg.env.moving = cfg.env.random_step = True
    assert {"env.moving_radius", "env.moving_period", "env.step_min", "env.step_max"} \
        <= read_keys(cfg)
    cfg.env.name = "baitworld"  # never moves: make_world turns moving off
    assert "env.moving_radius" not in read_keys(cfg) and "env.n_baits" in read_keys(cfg)


def test_readers_say_which_configuration_reads_a_key():
    assert readers("store.angle") == "store=vqe"
    assert readers("store.n") == "store=lattice|qblock|vqe|tiles"
    assert readers("env.n_baits") == "env=baitworld"
    assert readers("learner.temperature") == "learner.policy=softmax"
    assert readers("env.step_min") == "env.random_step=true (env=model1|baitworld)"
    assert readers("store.adapt.blocks") == "store=addition|integration with env=model2"
    assert "ch3_nn" in readers("nn.method")
    assert readers("store.adapt.magnification") == "no trial"


TASK_CASES = [("mountaincar", s, {}) for s in C.TASK_STORES] + [
    ("pendulum", "qblock", {"n_actions": 3}),
    ("gym", "vqe", {"id": "CartPole-v1", "obs_low": [-2.4, -3.0, -0.21, -3.5],
                    "obs_high": [2.4, 3.0, 0.21, 3.5]})]


@pytest.mark.parametrize(("task", "store", "env"), TASK_CASES,
                         ids=[f"{t}-{s}" for t, s, _ in TASK_CASES])
def test_every_key_a_task_trial_reads_is_declared(task, store, env):
    """The episodic tasks (vqe.agent.run_task_trial): the traced reads are declared, and
    the keys a thesis world reads (env.arena, learner.temperature, store.adapt.*) are not."""
    cfg = RunConfig(env=C.EnvConfig(name=task, max_steps=40, **env),
                    store=C.StoreConfig(name=store, n=3, radius=0.2, tilings=2,
                                        table_size=64),
                    budget=C.BudgetConfig(episodes=2, turns=10))
    declared = read_keys(cfg)
    with Tracer() as t:
        run_trial(cfg, 0)
    assert {"env.max_steps", "learner.alpha", "store.name"} <= t.reads <= declared, \
        sorted(t.reads - declared)
    assert not {"env.arena", "env.step", "learner.temperature", "store.adapt.temp_n",
                "store.angle" if store != "vqe" else "store.radius"} & declared
    assert ("env.id" in declared) == (task == "gym")
    assert ("env.n_actions" in declared) == (task == "pendulum")


ADAPT_TASK_CASES = [("addition", {"grouping": "blocks", "blocks": 4}),
                    ("addition", {"grouping": "lbg", "vote": "terminated"}),
                    ("integration", {"vote": "all", "merge_min_added": 6, "merge_target": 3,
                                     "merge_every": 50, "merge_stable_turns": 0})]


@pytest.mark.parametrize(("store", "adapt"), ADAPT_TASK_CASES,
                         ids=[f"{s}-{a.get('grouping', a.get('vote'))}"
                              for s, a in ADAPT_TASK_CASES])
def test_every_key_an_adaptive_task_trial_reads_is_declared(store, adapt):
    """The adaptive stores on a task (vqe.adapt.episodic), with trials that group and merge:
    the traced reads are declared; store.adapt.chunk (thesis worlds only) is not."""
    cfg = RunConfig(env=C.EnvConfig(name="cartpole", max_steps=40),
                    store=C.StoreConfig(name=store, adapt=C.AdaptConfig(
                        temp_n=3, stv_batch=20, target=6, first_scope="path", **adapt)),
                    budget=C.BudgetConfig(episodes=40, turns=10))
    declared = read_keys(cfg)
    with Tracer() as t:
        result = run_trial(cfg, 0)
    assert result.extra["added"].sum() > 2
    assert (result.extra["merged"].sum() > 0) == (store == "integration")  # rounds traced too
    assert {"store.adapt.stv_batch", "store.adapt.vote", "store.adapt.temp_max"} <= t.reads
    assert t.reads <= declared, sorted(t.reads - declared)
    assert "store.adapt.chunk" not in declared
