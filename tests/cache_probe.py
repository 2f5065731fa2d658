"""Run every compiled turn-loop specialisation in a given order, in this process, and check it.

    python tests/cache_probe.py ORDER_SEED OUT.json [all | fixed | CASE_ID,CASE_ID,...]

Used by tests/test_kernel_cache.py from fresh processes that share one numba cache
(``NUMBA_CACHE_DIR``): the first process fills the cache in one order, the second loads it in
another. Each case is checked here against an independent answer (the plain-Python twin for a
fixed store; for an adaptive store, the reference controller, whose kernel calls go straight
to the ``kernel(world, kind, dim, actions)`` loops instead of the chunk loops), and its
records are written to OUT.json (a hash per case) so that the test can also compare processes.
``ORDER_SEED`` 0 keeps the listed order; any other value shuffles it.
"""

from __future__ import annotations

import hashlib
import json
import random
import sys

import numpy as np

from vqe.adapt import runner as adapt_runner
from vqe.config import AdaptConfig, BudgetConfig, EnvConfig, RunConfig, StoreConfig
from vqe.kernels import turns
from vqe.trial import TrialRunner, run_trial
from vqe.twin import run_trial_twin


def _cfg(world: str, store: str, n_actions: int = 3, n_baits: int = 1, turns: int = 1500,
         episodes: int = 2, **store_kw) -> RunConfig:
    adapt = store_kw.pop("adapt", {})
    return RunConfig(env=EnvConfig(name=world, n_actions=n_actions, n_baits=n_baits),
                     store=StoreConfig(name=store, adapt=AdaptConfig(**adapt), **store_kw),
                     budget=BudgetConfig(episodes=episodes, turns=turns), seed=5)


_M2_ADD = {"target": 40, "stv_batch": 400, "chunk": 700}
_M1_ADD = {"target": 60, "stv_batch": 300}

# (case id, config): together they run every loop of vqe.kernels.turns.LOOPS, each
# specialised loop and each general one, and the chunk loops' four branches (adaptive cases).
CASES: tuple[tuple[str, RunConfig], ...] = (
    ("m2_lattice_4", _cfg("model2", "lattice", 4, n=6)),
    ("m2_lattice_3", _cfg("model2", "lattice", 3, n=6)),
    ("m2_qblock_4", _cfg("model2", "qblock", 4, n=6)),
    ("m2_vqe_4", _cfg("model2", "vqe", 4, n=6, angle=20.0)),
    ("m2_vqe_6", _cfg("model2", "vqe", 6, n=6, noise=2.0)),
    ("m2_radius_4", _cfg("model2", "radius", 4, radius=8.0)),
    ("m1_lattice", _cfg("model1", "lattice", n=6)),
    ("m1_qblock", _cfg("model1", "qblock", n=6)),
    ("m1_vqe", _cfg("model1", "vqe", n=6, angle=10.0)),
    ("m1_radius", _cfg("model1", "radius", radius=0.1)),
    ("b2_vqe", _cfg("baitworld", "vqe", n_baits=2, n=3)),
    ("b2_radius", _cfg("baitworld", "radius", n_baits=2, radius=0.1)),
    ("b3_radius", _cfg("baitworld", "radius", n_baits=3, radius=0.2)),
    ("m2_addition_4", _cfg("model2", "addition", 4, episodes=3, turns=30000, adapt=_M2_ADD)),
    ("m2_addition_3", _cfg("model2", "addition", 3, episodes=3, turns=30000, adapt=_M2_ADD)),
    ("m1_addition", _cfg("model1", "addition", episodes=2, turns=10000, adapt=_M1_ADD)),
    ("b2_addition", _cfg("baitworld", "addition", n_baits=2, episodes=2, turns=20000,
                         adapt={"target": 30, "stv_batch": 200, "temp_n": 4})),
)


def _digest(result) -> str:
    """Hash of a trial's deterministic output: the episode columns but ``seconds``, the
    extras, and the final store's arrays."""
    h = hashlib.sha256()
    for name in sorted(result.episodes):
        if name != "seconds":
            h.update(name.encode() + np.ascontiguousarray(result.episodes[name]).tobytes())
    for name in sorted(result.extra):
        h.update(name.encode() + np.ascontiguousarray(result.extra[name]).tobytes())
    for name, array in sorted(result.snapshot.arrays().items()):
        h.update(name.encode() + np.ascontiguousarray(array).tobytes())
    return h.hexdigest()


def _check_fixed(cfg: RunConfig, result) -> None:
    twin = run_trial_twin(cfg, 0)
    for col, values in (("rewards", twin.rewards), ("wall_hits", twin.wall_hits),
                        ("n_states", twin.n_states)):
        if not np.array_equal(result.episodes[col], values):
            raise AssertionError(f"{col}: kernel {result.episodes[col]} twin {values}")
    runner = TrialRunner(cfg, 0)
    runner.run(cfg.budget.episodes * cfg.budget.turns)
    count = int(runner.store.count[0])
    if not np.array_equal(runner.store.q[:count], twin.q):
        raise AssertionError("Q values differ from the twin's")


def _check_adaptive(cfg: RunConfig, result) -> None:
    make = adapt_runner.make_controller
    adapt_runner.make_controller = lambda runner: make(runner, False)
    try:
        reference = run_trial(cfg, 0)
    finally:
        adapt_runner.make_controller = make
    if not result.equals(reference):
        raise AssertionError("compiled chunk loop differs from the reference controller")
    if result.extra["added"].sum() == 0:
        raise AssertionError("no VQE was added: the case does not exercise the chunk loop")


def main(order_seed: int, out: str, which: str = "all") -> None:
    if which == "all":
        cases = list(CASES)
    elif which == "fixed":
        cases = [c for c in CASES if c[1].store.name != "addition"]
    else:
        chosen = which.split(",")
        cases = sorted((c for c in CASES if c[0] in chosen), key=lambda c: chosen.index(c[0]))
    if order_seed:
        random.Random(order_seed).shuffle(cases)
    digests, errors = {}, {}
    for case_id, cfg in cases:
        try:
            result = run_trial(cfg, 0)
            if cfg.store.name == "addition":
                _check_adaptive(cfg, result)
            else:
                _check_fixed(cfg, result)
            digests[case_id] = _digest(result)
        except Exception as err:  # noqa: BLE001 - every case is reported, the test fails
            errors[case_id] = f"{type(err).__name__}: {err}"
    loops = getattr(turns, "LOOPS", {})  # every specialisation, by (world, kind, dim, actions)
    ran = sorted(str(list(key)) for key, loop in loops.items() if loop.signatures)
    with open(out, "w") as f:
        json.dump({"order": [c for c, _ in cases], "digests": digests, "errors": errors,
                   "ran": ran, "loops": sorted(str(list(k)) for k in loops)}, f, indent=1)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2], *(sys.argv[3:4]))
