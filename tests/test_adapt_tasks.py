"""The addition and integration methods on the episodic tasks (vqe.adapt.episodic, docs/model.md
§6.11): STVs of whole episodes against a plain loop, sparse block votes against the dense ones,
the episodes' vote, and trials on 4-D CartPole that add (block counting, LBG) and merge VQEs,
checked against invariants computed apart (sites in the unit box, counts, the minimum-distance
rule, Delaunay neighbours for each merge); composition and determinism."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial import Delaunay
from test_classic_trial import assert_same

import vqe.adapt.controller as controller_module
from vqe.adapt.blocks import BlockVotes, SparseBlockVotes
from vqe.adapt.episodic import TaskAdaptation, task_temp_n
from vqe.adapt.stv import episode_stvs
from vqe.agent import Agent, run_task_trial
from vqe.config import (
    AdaptConfig,
    BudgetConfig,
    ConfigError,
    EnvConfig,
    LearnerConfig,
    RunConfig,
    StoreConfig,
)
from vqe.reads import read_keys
from vqe.result import ORIGIN_ADDED, ORIGIN_MERGED
from vqe.tasks import task_of
from vqe.trial import run_trial
from vqe.validation import validate

CARTPOLE = task_of(EnvConfig(name="cartpole"))  # the twin's box (float32 bounds as float64)
CARTPOLE_BOX = (CARTPOLE.obs_low.tolist(), CARTPOLE.obs_high.tolist())


# ------------------------------------------------------------------ STVs of an episode
def plain_episode_stvs(obs, nobs, act, row, turn0):
    """The definition, one step at a time: a run goes on while the action stays the same."""
    out = []
    t = 0
    while t < len(act):
        s = t
        while t + 1 < len(act) and act[t + 1] == act[s]:
            t += 1
        last = t == len(act) - 1
        out.append((list(obs[s]), list(nobs[t]), int(act[s]), int(row[s]),
                    -1 if last else int(row[t + 1]), t - s + 1, turn0 + t, last))
        t += 1
    return out


@pytest.mark.parametrize("seed", range(6))
def test_episode_stvs_are_the_maximal_runs_of_one_action(seed):
    rng = np.random.default_rng(seed)
    t = int(rng.integers(1, 60))
    act = np.repeat(rng.integers(0, 3, t), rng.integers(1, 4, t))[:t]  # runs of 1..3 steps
    obs, nobs = rng.random((t, 4)), rng.random((t, 4))
    row = rng.integers(0, 50, t)
    got = episode_stvs(obs, nobs, act, row, turn0=1000 * seed)
    want = plain_episode_stvs(obs, nobs, act, row, 1000 * seed)
    assert len(got) == len(want) and int(got.final.sum()) == 1 and got.final[-1]
    for k, w in enumerate(want):
        g = (list(got.start[k]), list(got.end[k]), int(got.action[k]), int(got.start_row[k]),
             int(got.end_row[k]), int(got.length[k]), int(got.turn[k]), bool(got.final[k]))
        assert g == w
    assert int(got.length.sum()) == t  # the runs cover the episode, no run spans two


# ------------------------------------------------------------------ sparse block votes
@pytest.mark.parametrize(("dim", "blocks", "n_actions"), [(2, 6, 3), (3, 4, 2)])
def test_sparse_block_votes_equal_the_dense_ones(dim, blocks, n_actions):
    rng = np.random.default_rng(dim)
    lo, hi = np.zeros(dim), np.ones(dim)
    dense = BlockVotes(lo, hi, blocks, n_actions, 7.5, fast=False)
    sparse = SparseBlockVotes(lo, hi, blocks, n_actions, 7.5)
    for batch in range(12):
        # clustered points, so that groups cross the threshold; some on the box's faces
        pts = np.clip(rng.normal(0.5, 0.2, (40, dim)), 0.0, 1.0)
        act = rng.integers(0, n_actions, 40)
        dense.add(pts, act)
        sparse.add(pts, act)
        for g, k in sparse._slot.items():  # every occupied group, to the bit
            assert sparse.count[k] == dense.count[g] and sparse.crossed[k] == dense.crossed[g]
            assert np.array_equal(sparse.sums[k], dense.sums[g])
        assert int(sparse.count.sum()) == int(dense.count.sum())
        dc, dg, da = dense.candidates()
        sc, sg, sa = sparse.candidates()
        assert np.array_equal(dc, sc) and np.array_equal(dg, sg) and np.array_equal(da, sa)
        if batch % 4 == 3:  # evaluated groups start again; every few batches all do
            dense.clear(dg)
            sparse.clear(sg)
        if batch == 8:
            dense.clear()
            sparse.clear()
    assert len(sparse._slot) < blocks**dim * n_actions  # only the occupied groups exist


def test_sparse_votes_cost_nothing_in_six_dimensions():
    v = SparseBlockVotes(np.zeros(6), np.ones(6), 30, 3, 0.5)  # 30^6 x 3 = 2.2e9 groups
    v.add(np.full((3, 6), 0.999), np.array([2, 2, 1]))
    cent, groups, act = v.candidates()
    assert v.count.shape == (2,) and groups.tolist() == [(30**6 - 1) * 3 + 2,
                                                         (30**6 - 1) * 3 + 1]
    assert act.tolist() == [2, 1] and np.array_equal(cent, np.full((2, 6), 0.999))


# ------------------------------------------------------------------ the vote, the lattice
def test_the_vote_and_the_temporary_lattice():
    cfg = RunConfig(env=EnvConfig(name="cartpole"),
                    store=StoreConfig(name="addition", adapt=AdaptConfig(vote_window=3)))
    ad = TaskAdaptation(cfg, 4, 2, np.zeros((625, 2)), 1, lambda k: np.zeros((k, 2)))
    returns = [10.0, 5.0, 7.0, 7.0, 20.0, 1.0]
    got = [ad.votes(r, False) for r in returns]
    window = []
    want = []
    for r in returns:  # at least the mean of the last three returns, itself included
        window = (window + [r])[-3:]
        want.append(r >= sum(window) / len(window))
    assert got == want == [True, False, False, True, True, False]
    ad.cfg.vote = "terminated"
    assert [ad.votes(0.0, t) for t in (True, False)] == [True, False]
    assert [task_temp_n(10, 1000, d) for d in (2, 3, 4, 6)] == [10, 10, 5, 3]
    assert task_temp_n(4, 1000, 4) == 4 and task_temp_n(10, 1, 3) == 1


# ------------------------------------------------------------------ trials on CartPole
def cartpole(store: str, episodes: int, seed: int = 1, **adapt) -> RunConfig:
    return RunConfig(env=EnvConfig(name="cartpole"),
                     store=StoreConfig(name=store, adapt=AdaptConfig(**adapt)), trials=1,
                     seed=seed, budget=BudgetConfig(episodes=episodes),
                     learner=LearnerConfig(alpha=0.1, gamma=0.99, epsilon=0.1, q_init=0.0))


def check_additions(result, cfg, n_actions=2):
    """Invariants of an addition trial, from its records alone: the unit box, the counts, the
    stages, the minimum-distance rule of every grouping."""
    a, ex, ep = cfg.store.adapt, result.extra, result.episodes
    snap = result.snapshot
    low, high = np.asarray(CARTPOLE_BOX[0]), np.asarray(CARTPOLE_BOX[1])
    u = (snap.sites - low) / (high - low)  # the snapshot is in observation units
    assert (u >= 0.0).all() and (u <= 1.0).all()
    first = int(np.flatnonzero(ex["added"])[0])
    assert ep["n_states"][first] == ex["added"][first] <= n_actions  # one VQE per action
    assert (ep["n_states"][:first] == task_temp_n(a.temp_n, a.temp_max, 4) ** 4).all()
    grown = np.diff(ep["n_states"][first:].astype(np.int64))
    assert np.array_equal(grown, ex["added"][first + 1:] - ex["merged"][first + 1:])
    assert (snap.origin == ORIGIN_ADDED).all() and len(snap.sites) == ep["n_states"][-1]
    assert np.array_equal(np.unique(snap.stage), np.arange(1, ex["stage"][-1] + 1))
    for k in range(2, int(snap.stage.max()) + 1):  # each grouping after the first stage
        old, new = u[snap.stage < k], u[snap.stage == k]
        d_old = np.sqrt(((old[:, None] - old[None]) ** 2).sum(-1))
        d_old[np.diag_indices_from(d_old)] = np.inf
        radius = a.ratio * d_old.min() if len(old) > 1 else 0.0
        d_new = np.sqrt(((new[:, None] - np.vstack([old, new])[None]) ** 2).sum(-1))
        for i in range(len(new)):  # from the VQEs before, and from the new ones before it
            assert d_new[i, : len(old) + i].min() >= radius


def test_addition_by_lbg_on_cartpole_adds_vqes():
    cfg = cartpole("addition", 250, temp_n=4, stv_batch=100, target=24, first_scope="path",
                   grouping="lbg", ratio=0.3)
    r = run_trial(cfg, 0)
    assert r.extra["added"].sum() == r.episodes["n_states"][-1] == 24  # the target, reached
    assert r.extra["stage"][-1] >= 4 and r.extra["merged"].sum() == 0
    assert (r.extra["voted"] == 1).any() and (r.extra["voted"] == 0).any()
    check_additions(r, cfg)


def test_addition_by_block_counting_on_cartpole_adds_vqes():
    cfg = cartpole("addition", 300, temp_n=4, stv_batch=100, target=40, first_scope="path",
                   grouping="blocks", blocks=4, ratio=0.3)
    r = run_trial(cfg, 0)
    assert r.extra["stage"][-1] >= 3 and r.episodes["n_states"][-1] > 2
    check_additions(r, cfg)


def test_integration_on_cartpole_merges_delaunay_neighbours(monkeypatch):
    rounds = []
    apply = controller_module.apply_merges

    def recorded(current, pairs, stage, **kw):
        new = apply(current, pairs, stage, **kw)
        rounds.append((current, np.array(pairs), new))
        return new

    monkeypatch.setattr(controller_module, "apply_merges", recorded)
    cfg = cartpole("integration", 260, temp_n=4, stv_batch=100, merge_min_added=30,
                   merge_target=15, first_scope="path", ratio=0.3, merge_every=1000,
                   merge_stable_turns=500)
    r = run_trial(cfg, 0)
    assert rounds and r.extra["merged"].sum() == sum(len(p) for _, p, _ in rounds) > 0
    assert r.extra["added"].sum() == 30 and r.episodes["n_states"][-1] >= 15
    for cur, pairs, new in rounds:
        sites = cur.sites
        indptr, nb = Delaunay(sites).vertex_neighbor_vertices
        greedy = np.argmax(cur.q, axis=1)
        assert len(np.unique(pairs)) == pairs.size  # one merge per VQE and round
        assert len(new) == len(cur) - len(pairs) >= 15
        for i, j in pairs:
            assert j in nb[indptr[i]:indptr[i + 1]]  # Delaunay neighbours in 4-D
            assert cur.origin[i] == cur.origin[j] == ORIGIN_ADDED
            assert greedy[i] == greedy[j]
            mid = 0.5 * (sites[i] + sites[j])
            assert np.all(np.abs(new.sites - mid).max(1).min() == 0.0)
        assert (new.origin[-len(pairs):] == ORIGIN_MERGED).all()
    snap_u = (r.snapshot.sites - CARTPOLE_BOX[0]) / np.subtract(*CARTPOLE_BOX[::-1])
    assert (snap_u >= 0).all() and (snap_u <= 1).all()
    over = r.extra["over_integration"]
    assert np.isfinite(over).sum() == len(rounds) and ((over[np.isfinite(over)] >= 0)
                                                      & (over[np.isfinite(over)] <= 1)).all()


def test_same_config_and_seed_same_records_and_gymnasiums_own_cartpole_agrees():
    cfg = cartpole("integration", 300, seed=4, temp_n=3, stv_batch=40, merge_min_added=16,
                   merge_target=8, first_scope="path", ratio=0.3, merge_every=500,
                   merge_stable_turns=200)
    a = run_trial(cfg, 1)
    assert a.extra["added"].sum() > 2 and a.extra["merged"].sum() > 0
    assert_same(a, run_trial(cfg, 1))
    # env=gym with Gymnasium's own CartPole-v1 and the twin's box: the same trial, bit for bit
    gym_cfg = dataclasses.replace(cfg)
    gym_cfg.env = EnvConfig(name="gym", id="CartPole-v1", obs_low=CARTPOLE_BOX[0],
                            obs_high=CARTPOLE_BOX[1])
    assert np.array_equal(task_of(gym_cfg.env).obs_low, task_of(cfg.env).obs_low)
    assert_same(a, run_task_trial(gym_cfg, 1))


def test_the_agent_api_learns_with_an_adaptive_store():
    env = gym.make("vqe/CartPole-v1")
    agent = Agent(env.observation_space, env.action_space, store="addition", seed=3,
                  obs_low=CARTPOLE_BOX[0], obs_high=CARTPOLE_BOX[1],
                  adapt={"temp_n": 3, "stv_batch": 30, "target": 8, "first_scope": "path"})
    table = agent.learn(env, episodes=40)
    assert table["n_states"].iloc[0] == 81 and table["n_states"].iloc[-1] <= 8
    assert agent.adaptation.addition.n_added == table["n_states"].iloc[-1]
    with pytest.raises(NotImplementedError, match="learn"):
        agent.act(env.reset(seed=0)[0])


# ------------------------------------------------------------------ composition
def test_composition_accepts_the_adaptive_stores_on_tasks_and_checks_their_keys():
    for env in (EnvConfig(name="cartpole"), EnvConfig(name="acrobot"),
                EnvConfig(name="mountaincar"), EnvConfig(name="pendulum"),
                EnvConfig(name="gym", id="MountainCar-v0")):
        for store in ("addition", "integration"):
            validate(RunConfig(env=env, store=StoreConfig(name=store)))
    bad = [({"vote": "best"}, "store.adapt.vote='best' is out of range: allowed mean"),
           ({"grouping": "kmeans"}, "store.adapt.grouping='kmeans' is out of range"),
           ({"vote_window": 0}, "store.adapt.vote_window=0 is out of range: allowed >= 1"),
           ({"temp_max": 0}, "store.adapt.temp_max=0 is out of range"),
           ({"grouping": "blocks", "blocks": 10**4}, "store.adapt.blocks=10000 is out of range")]
    for adapt, message in bad:
        with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
            validate(RunConfig(env=EnvConfig(name="acrobot"),
                               store=StoreConfig(name="addition", adapt=AdaptConfig(**adapt))))
    with pytest.raises(ConfigError, match="for the trace of an episode of 1000000000 steps"):
        validate(RunConfig(env=EnvConfig(name="cartpole", max_steps=10**9),
                           store=StoreConfig(name="integration")))
    with pytest.raises(ConfigError, match="store.adapt.grouping='lbg' is out of range: allowed "
                       "auto in env=model2"):
        validate(RunConfig(store=StoreConfig(name="addition", adapt=AdaptConfig(grouping="lbg"))))


def test_what_an_adaptive_task_trial_reads():
    keys = read_keys(cartpole("addition", 2, grouping="blocks"))
    assert {"store.adapt.blocks", "store.adapt.vote", "store.adapt.vote_window",
            "store.adapt.temp_max", "store.adapt.target"} <= keys
    assert not {"store.adapt.chunk", "store.adapt.lbg_step", "env.arena"} & keys
    keys = read_keys(cartpole("integration", 2, vote="terminated"))
    assert {"store.adapt.lbg_step", "store.adapt.merge_every"} <= keys
    assert not {"store.adapt.vote_window", "store.adapt.blocks", "store.adapt.target"} & keys
