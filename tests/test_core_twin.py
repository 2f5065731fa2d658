"""The compiled kernel and the plain-Python twin agree bit for bit (they share the stream).

Each case states what must run (world, store, their keywords, the number of actions and the
observation's dimensions); its id is made from those, and the test reads the trial's own state
(the world's arrays, the store's arrays, the policy code) back into the same terms, so a case
that runs another configuration than its id names fails. The case table is immutable (tuples
and read-only mappings): a test cannot change the configuration the next case runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np
import pytest

from vqe.config import BudgetConfig, EnvConfig, LearnerConfig, RunConfig, StoreConfig
from vqe.kernels.stores import KIND_LATTICE, KIND_QBLOCK, KIND_RADIUS, KIND_SITES
from vqe.kernels.turns import POLICY_CODES
from vqe.trial import TrialRunner, run_trial
from vqe.twin import run_trial_twin
from vqe.worlds.spec import BAITVIEW, BUGPOS

POLICIES = ("egreedy", "softmax", "roulette")
WORLD_KINDS = MappingProxyType({"model2": BUGPOS, "model1": BAITVIEW, "baitworld": BAITVIEW})
STORE_KINDS = MappingProxyType({"lattice": KIND_LATTICE, "qblock": KIND_QBLOCK,
                                "vqe": KIND_SITES, "radius": KIND_RADIUS})


class Case(NamedTuple):
    """A twin configuration. ``n_actions`` and ``dim`` (observation dimensions) are stated,
    not derived, so that the test can hold the trial to them."""

    env: str
    store: str
    store_kw: Mapping[str, Any]
    env_kw: Mapping[str, Any]
    n_actions: int
    dim: int

    @property
    def id(self) -> str:
        kws = [f"{k}={v}" for k, v in (*self.store_kw.items(), *self.env_kw.items())
               if k != "n_actions"]  # stated by A<n>
        return "-".join([self.env, self.store, *kws, f"A{self.n_actions}", f"D{self.dim}"])


def case(env, store, store_kw, env_kw, n_actions, dim) -> Case:
    return Case(env, store, MappingProxyType(dict(store_kw)), MappingProxyType(dict(env_kw)),
                n_actions, dim)


CASES = (
    case("model2", "lattice", {}, {}, 4, 2),
    case("model2", "vqe", {"n": 8, "angle": 30.0, "noise": 3.0},
         {"n_actions": 6, "action_angle": 15.0}, 6, 2),
    case("model2", "vqe", {"n": 6, "arrangement": "random"}, {"n_actions": 3}, 3, 2),
    case("model2", "qblock", {"n": 7}, {"terminal": True}, 4, 2),
    case("model1", "vqe", {"n": 7}, {"random_step": True, "moving": True}, 3, 2),
    case("model1", "lattice", {"n": 5}, {}, 3, 2),
    case("baitworld", "radius", {"radius": 0.1}, {"n_baits": 2}, 3, 4),
    case("baitworld", "radius", {"radius": 0.02}, {"n_baits": 1}, 3, 2),  # lists move, grows
    case("baitworld", "radius", {"radius": 0.2}, {"n_baits": 3}, 3, 6),  # 6-D: one bucket
    case("baitworld", "qblock", {"n": 4}, {"n_baits": 3}, 3, 6),
)


def config(c: Case, policy: str) -> RunConfig:
    return RunConfig(env=EnvConfig(name=c.env, **{"n_actions": c.n_actions, **c.env_kw}),
                     store=StoreConfig(name=c.store, **c.store_kw),
                     learner=LearnerConfig(policy=policy),
                     budget=BudgetConfig(episodes=2, turns=1500), seed=3)


def what_ran(r: TrialRunner, c: Case) -> dict[str, Any]:
    """The configuration, in the case's terms, read from the trial's arrays (not its config)."""
    w, st = r.world, r.store
    count = int(st.count[0])
    env = {"n_actions": w.n_actions, "action_directions": w.geo.shape[0] if c.env == "model2"
           else None, "terminal": w.params.terminal,
           "random_step": getattr(w.params, "random_step", False),  # Model II has neither
           "moving": getattr(w.params, "moving", False)}
    if "action_angle" in c.env_kw:
        env["action_angle"] = round(math.degrees(math.atan2(w.geo[0, 1], w.geo[0, 0])), 9)
    if c.env == "baitworld":
        env["n_baits"] = w.geo.shape[0]
    store: dict[str, Any] = {"q_columns": st.q.shape[1]}
    if st.kind in (KIND_LATTICE, KIND_QBLOCK):
        store["n"] = int(st.n[0])
    if st.kind in (KIND_LATTICE, KIND_SITES):
        store["rows"] = count
    if st.kind == KIND_SITES:  # a VQE set known as a lattice keeps its n; any other: 0
        store["lattice_n"] = int(st.n[0])
    if st.kind == KIND_RADIUS:
        store["radius"] = math.sqrt(st.params.radius_sq)
    return {"world": w.kind, "dim": w.dim, "store": st.kind, "policy": r.learner.policy, "env": env,
            "store_kw": store}


def what_the_id_says(c: Case, policy: str) -> dict[str, Any]:
    s = {"n": 10, "arrangement": "lattice", "angle": 0.0, "noise": 0.0, **c.store_kw}
    e = {"terminal": False, "random_step": False, "moving": False, **c.env_kw}
    env = {"n_actions": c.n_actions, "action_directions": c.n_actions if c.env == "model2"
           else None, "terminal": e["terminal"], "random_step": e["random_step"],
           "moving": e["moving"]}
    if "action_angle" in c.env_kw:
        env["action_angle"] = e["action_angle"]
    if c.env == "baitworld":
        env["n_baits"] = e["n_baits"]
    store: dict[str, Any] = {"q_columns": c.n_actions}
    if c.store in ("lattice", "qblock"):
        store["n"] = s["n"]
    if c.store in ("lattice", "vqe"):
        store["rows"] = s["n"] ** c.dim
    if c.store == "vqe":
        plain = s["arrangement"] == "lattice" and s["angle"] == 0.0 and s["noise"] == 0.0
        store["lattice_n"] = s["n"] if plain else 0
    if c.store == "radius":
        store["radius"] = pytest.approx(s["radius"], rel=1e-12)
    return {"world": WORLD_KINDS[c.env], "dim": c.dim, "store": STORE_KINDS[c.store],
            "policy": POLICY_CODES[policy], "env": env, "store_kw": store}


def test_the_case_table_is_immutable():
    with pytest.raises(AttributeError):
        CASES[1].env_kw.pop("n_actions")  # the bug this table once had
    with pytest.raises(TypeError):
        CASES[1].store_kw["n"] = 9
    with pytest.raises(AttributeError):
        CASES[1].n_actions = 4
    assert len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("policy", POLICIES)
@pytest.mark.parametrize("c", CASES, ids=[c.id for c in CASES])
def test_kernel_equals_twin(c, policy):
    cfg = config(c, policy)
    kernel = run_trial(cfg, 1)
    twin = run_trial_twin(cfg, 1)
    for col, values in [("rewards", twin.rewards), ("wall_hits", twin.wall_hits),
                        ("n_states", twin.n_states)]:
        np.testing.assert_array_equal(kernel.episodes[col], values)
    r = TrialRunner(cfg, 1)
    assert what_ran(r, c) == what_the_id_says(c, policy)  # before any turn: the set-up
    r.run(3000)
    count = int(r.store.count[0])
    assert twin.q.shape == (count, c.n_actions)
    np.testing.assert_array_equal(r.store.q[:count], twin.q)  # bit-identical Q values
    np.testing.assert_array_equal(r.store.visits[:count], twin.visits)
    if twin.sites is not None:
        np.testing.assert_array_equal(r.store.sites[:count], twin.sites)
    assert kernel.episodes["rewards"].sum() + kernel.episodes["wall_hits"].sum() > 0
