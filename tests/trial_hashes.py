"""The configurations whose trial records tests/test_trial_hashes.py holds to fixed hashes.

Hashed BEFORE the kernel took named parameter records (issue 15 item 1), on the positional
loop, and stored in tests/trial_hashes.json: the refactor must give the same bytes. Every
world x store kind x policy, plus the world switches (random steps, a moving area, terminal
entries, other action counts, more baits), VQE arrangements and growing stores that double.
Budgets are tiny; the adaptive stores get small batches so every phase runs.

``python tests/trial_hashes.py`` rewrites the JSON file: only for a change meant to change
trials, said so in its commit.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from pathlib import Path

import numpy as np

from vqe import config as C
from vqe.config import POLICIES, STORES, WORLDS, RunConfig
from vqe.records.snapshots import npz_bytes
from vqe.trial import run_trial

HASH_FILE = Path(__file__).with_name("trial_hashes.json")


def tiny(world: str, store: str, policy: str, turns: int = 0, **env) -> RunConfig:
    """A small trial: 2 episodes; adaptive stores with batches small enough to reach their
    first stage, next stages and (integration) merge rounds."""
    cfg = RunConfig()
    fields = {"name": world, "n_actions": 4 if world == "model2" else 3,
              "n_baits": 2 if world == "baitworld" else 1}
    if world == "model2":
        fields["reward_radius"] = 25.0  # rewards from the first episode on a small lattice
    cfg.env = C.EnvConfig(**{**fields, **env})
    cfg.store = C.StoreConfig(name=store, n=5, radius=0.2, adapt=C.AdaptConfig(
        temp_n=4, stv_batch=30, blocks=4, target=24, merge_min_added=24, merge_target=12,
        merge_every=500, merge_stable_turns=500, chunk=100, lbg_max_iter=5))
    cfg.learner.policy = policy
    adaptive = store in C.ADAPTIVE_STORES
    cfg.budget = C.BudgetConfig(episodes=2, turns=turns or (6000 if adaptive else 1500))
    return cfg


def _case(name, world, store, policy, turns=0, store_fields=None, learner=None, **env):
    cfg = tiny(world, store, policy, turns, **env)
    for k, v in (store_fields or {}).items():
        if k == "adapt":  # a dict of store.adapt fields
            for a, b in v.items():
                setattr(cfg.store.adapt, a, b)
        else:
            setattr(cfg.store, k, v)
    for k, v in (learner or {}).items():
        setattr(cfg.learner, k, v)
    return name, cfg


def cases() -> list[tuple[str, RunConfig]]:
    """(name, configuration) of every hashed trial."""
    out = [_case(f"{w}-{s}-{p}", w, s, p)
           for w, s, p in itertools.product(WORLDS, STORES, POLICIES)]
    extra = [
        # world switches
        ("model1-lattice-egreedy-random_step", "model1", "lattice", "egreedy", 0, None, None,
         {"random_step": True}),
        ("model1-vqe-softmax-moving", "model1", "vqe", "softmax", 0, None, None,
         {"moving": True, "moving_period": 700}),
        ("model1-qblock-egreedy-moving-random_step", "model1", "qblock", "egreedy", 0, None,
         None, {"moving": True, "random_step": True, "moving_period": 500}),
        ("model1-addition-egreedy-moving-random_step", "model1", "addition", "egreedy", 0,
         None, None, {"moving": True, "random_step": True}),
        ("model1-integration-egreedy-moving", "model1", "integration", "egreedy", 0, None,
         None, {"moving": True}),
        ("model1-radius-roulette-random_step", "model1", "radius", "roulette", 0, None, None,
         {"random_step": True}),
        ("baitworld-qblock-egreedy-random_step", "baitworld", "qblock", "egreedy", 0, None,
         None, {"random_step": True}),
        ("baitworld-radius-egreedy-random_step", "baitworld", "radius", "egreedy", 0, None,
         None, {"random_step": True}),
        ("model2-lattice-egreedy-terminal", "model2", "lattice", "egreedy", 0, None, None,
         {"terminal": True}),
        ("model1-vqe-egreedy-terminal", "model1", "vqe", "egreedy", 0, None, None,
         {"terminal": True}),
        ("baitworld-lattice-softmax-terminal", "baitworld", "lattice", "softmax", 0, None,
         None, {"terminal": True}),
        ("model2-radius-egreedy-terminal", "model2", "radius", "egreedy", 0, None, None,
         {"terminal": True}),
        ("model2-integration-egreedy-terminal", "model2", "integration", "egreedy", 0, None,
         None, {"terminal": True}),
        ("model1-lattice-egreedy-turn45-half8", "model1", "lattice", "egreedy", 0, None, None,
         {"turn_angle": 45.0, "bait_half": 8.0}),
        ("model2-lattice-egreedy-rewards", "model2", "lattice", "egreedy", 0, None, None,
         {"goal_reward": 2.5, "wall_reward": -0.5, "step": 7.0, "arena": 80.0}),
        # other action counts and angles (Model II's general loops)
        ("model2-lattice-egreedy-a6", "model2", "lattice", "egreedy", 0, None, None,
         {"n_actions": 6, "action_angle": 15.0}),
        ("model2-vqe-egreedy-a8", "model2", "vqe", "egreedy", 0, None, None,
         {"n_actions": 8}),
        ("model2-qblock-softmax-a3", "model2", "qblock", "softmax", 0, None, None,
         {"n_actions": 3, "action_angle": 45.0}),
        ("model2-radius-egreedy-a6", "model2", "radius", "egreedy", 0, None, None,
         {"n_actions": 6}),
        ("model2-addition-egreedy-a6", "model2", "addition", "egreedy", 0, None, None,
         {"n_actions": 6}),
        ("model2-integration-egreedy-a8", "model2", "integration", "egreedy", 0, None, None,
         {"n_actions": 8}),
        # more baits (the general bait-world loops)
        ("baitworld3-lattice-egreedy", "baitworld", "lattice", "egreedy", 0,
         {"n": 3}, None, {"n_baits": 3}),
        ("baitworld3-vqe-egreedy", "baitworld", "vqe", "egreedy", 0, {"n": 3}, None,
         {"n_baits": 3}),
        ("baitworld3-radius-egreedy", "baitworld", "radius", "egreedy", 0, {"radius": 0.3},
         None, {"n_baits": 3}),
        ("baitworld3-qblock-roulette", "baitworld", "qblock", "roulette", 0, None, None,
         {"n_baits": 3}),
        ("baitworld1-vqe-egreedy", "baitworld", "vqe", "egreedy", 0, None, None,
         {"n_baits": 1}),
        ("baitworld3-addition-egreedy", "baitworld", "addition", "egreedy", 0, None, None,
         {"n_baits": 3}),
        # VQE arrangements
        ("model2-vqe-egreedy-random", "model2", "vqe", "egreedy", 0,
         {"arrangement": "random", "n": 6}, None, {}),
        ("model2-vqe-egreedy-rotated-noisy", "model2", "vqe", "egreedy", 0,
         {"angle": 30.0, "noise": 3.0, "n": 7}, None, {}),
        ("model1-vqe-egreedy-random", "model1", "vqe", "egreedy", 0,
         {"arrangement": "random", "n": 6}, None, {}),
        ("model1-vqe-roulette-rotated", "model1", "vqe", "roulette", 0,
         {"angle": 20.0, "noise": 0.01}, None, {}),
        ("baitworld-vqe-egreedy-random", "baitworld", "vqe", "egreedy", 0,
         {"arrangement": "random", "n": 4}, None, {}),
        # larger stores, growing stores that double, other learners
        ("model2-lattice-egreedy-n20", "model2", "lattice", "egreedy", 3000, {"n": 20}, None,
         {"reward_radius": 5.0}),
        ("model2-qblock-egreedy-n40-grows", "model2", "qblock", "egreedy", 4000, {"n": 40},
         None, {}),
        ("model1-radius-egreedy-small-grows", "model1", "radius", "egreedy", 4000,
         {"radius": 0.03}, None, {}),
        ("baitworld-radius-egreedy-small-grows", "baitworld", "radius", "egreedy", 3000,
         {"radius": 0.08}, None, {}),
        ("model2-radius-egreedy-small-grows", "model2", "radius", "egreedy", 3000,
         {"radius": 3.0}, None, {}),
        ("model2-vqe-softmax-learner", "model2", "vqe", "softmax", 0, None,
         {"alpha": 0.3, "gamma": 0.7, "temperature": 0.5, "q_init": 0.2}, {}),
        ("model1-lattice-egreedy-learner", "model1", "lattice", "egreedy", 0, None,
         {"alpha": 0.5, "gamma": 0.5, "epsilon": 0.05, "q_init": 1.0}, {}),
        ("model1-qblock-roulette-qinit", "model1", "qblock", "roulette", 0, None,
         {"q_init": 0.5}, {}),
        # Model I's irregular sets run long enough untraced for the polar sites table
        # (vqe.kernels.polar_sites; TrialRunner.table_min_turns): hashed on main before it
        ("model1-vqe-egreedy-jittered-table", "model1", "vqe", "egreedy", 12_000,
         {"n": 13, "noise": 0.03}, None, {}),
        ("model1-vqe-softmax-random-table", "model1", "vqe", "softmax", 12_000,
         {"arrangement": "random", "n": 10}, None, {"random_step": True}),
        ("model1-vqe-egreedy-jittered-moving-table", "model1", "vqe", "egreedy", 12_000,
         {"n": 20, "noise": 0.01}, None, {"moving": True, "moving_period": 3000}),
        ("model1-integration-egreedy-table", "model1", "integration", "egreedy", 12_000,
         {"adapt": {"merge_target": 16}}, None, {"random_step": True}),
        ("model1-addition-roulette-moving-table", "model1", "addition", "roulette", 12_000,
         None, None, {"moving": True}),
    ]
    for name, w, s, p, turns, store_fields, learner, env in extra:
        out.append(_case(name, w, s, p, turns, store_fields, learner, **env))
    return out


def trial_hash(cfg: RunConfig, trial: int = 0) -> str:
    """sha256 of everything ``run_trial`` returns but the timing column: episode columns,
    adaptive extras, the snapshot's arrays and the trial's seed."""
    r = run_trial(cfg, trial)
    h = hashlib.sha256()
    h.update(str(r.seed).encode())
    for k in sorted(r.episodes):
        if k != "seconds":
            h.update(k.encode())
            h.update(np.ascontiguousarray(r.episodes[k]).tobytes())
    for k in sorted(r.extra):
        h.update(k.encode())
        h.update(np.ascontiguousarray(r.extra[k]).tobytes())
    h.update(npz_bytes(r.snapshot.arrays()))
    return h.hexdigest()


TRIALS = (0, 1)  # each configuration's trials hashed (different seeds, bait positions)


def compute() -> dict[str, str]:
    """``{"<case>/<trial>": hash}`` of every case and trial."""
    return {f"{name}/{k}": trial_hash(cfg, k) for name, cfg in cases() for k in TRIALS}


if __name__ == "__main__":
    hashes = compute()
    HASH_FILE.write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n")
    print(f"{len(hashes)} trials hashed into {HASH_FILE}")
