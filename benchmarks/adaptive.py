"""Speed of the adaptive stores against the fixed VQE store of the same size (issue 4).

:func:`cases` returns ``{name: turns per second}`` for

- ``model2_addition``: Model II (4 actions), ``store=addition`` (block counting, target 196,
  Table 6.2's ratio for N = 4), as in ``ch6_m2_addition``;
- ``model2_vqe14``: the same world on the fixed 14 x 14 VQE lattice (``store=vqe store.n=14``);
- ``model1_integration``: Model I with step lengths from [2, 5) (``ch7_integration``),
  ``store=integration`` (LBG addition to 300, merges down to 169);
- ``model1_vqe13``: the same world on the fixed 13 x 13 VQE lattice.

Each case is one trial (``vqe.trial.run_trial``, trial 0) of ``episodes`` x ``turns`` turns;
its rate is turns / the trial's process CPU seconds (``clock="process"``, the default: on a
shared machine a descheduled process loses wall time, not CPU time), or / the wall-clock
seconds of its episodes as the trial records them (``clock="wall"``). The
four cases run back to back, ``repeats`` times, after a short run of each compiles everything;
each rate is the median over the repeats, and :func:`ratios` divides each adaptive rate by its
reference's (:func:`paired_ratios`: the median of the rounds' own ratios). The target is a
ratio >= 0.5. The Model I reference, a lattice, takes the turn loop's polar shortcut
(``vqe.kernels.polar``); the adaptive trial's traced turns cannot (the trace needs the
observation), and its ratio fell from about 0.58 to 0.33 when the shortcut came (e500c28);
once its set stops changing, its untraced turns take the polar sites table
(``vqe.kernels.polar_sites``), and with the work between chunks compiled and one candidate
grid for all its sets (``vqe.stores.edited_grid``) ``make bench`` measured 0.522 (29ab897).
Timings are noisy on a shared machine: compare ratios from one call, not rates across calls.

``python -m benchmarks.adaptive [--episodes 10] [--turns 100000] [--repeats 3] [--clock
process]`` prints the rates and both ratios as JSON; ``make bench`` runs 7 rounds
(``benchmarks.run``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from vqe.config import BudgetConfig, EnvConfig, RunConfig, StoreConfig
from vqe.trial import run_trial

PAIRS = {"model2_addition": "model2_vqe14", "model1_integration": "model1_vqe13"}
RATIO_BY_ACTIONS = {"3": 0.5, "4": 0.5, "6": 1.0, "7": 0.8}  # ch6_m2_addition (Table 6.2)


def configs(episodes: int = 10, turns: int = 100_000) -> dict[str, RunConfig]:
    """The four benchmark configurations (see the module docstring)."""
    budget = BudgetConfig(name="thesis", episodes=episodes, turns=turns)

    def model2(store: StoreConfig) -> RunConfig:
        return RunConfig(env=EnvConfig(name="model2", n_actions=4), store=store,
                         budget=budget)

    def model1(store: StoreConfig) -> RunConfig:
        env = EnvConfig(name="model1", n_actions=3, random_step=True, step_min=2.0,
                        step_max=5.0)
        return RunConfig(env=env, store=store, budget=budget)

    addition = StoreConfig(name="addition", n=14)
    addition.adapt.target = 196
    addition.adapt.ratio_by_actions = dict(RATIO_BY_ACTIONS)
    integration = StoreConfig(name="integration", n=13)
    integration.adapt.target = 169
    return {
        "model2_addition": model2(addition),
        "model2_vqe14": model2(StoreConfig(name="vqe", n=14)),
        "model1_integration": model1(integration),
        "model1_vqe13": model1(StoreConfig(name="vqe", n=13)),
    }


CLOCKS = ("process", "wall")


def turns_per_second(cfg: RunConfig, trial: int = 0, clock: str = "process") -> float:
    """Turns per second of one trial: over the process CPU time of the whole trial
    (``clock="process"``: robust on a shared machine, where a descheduled process loses wall
    time, setup included but negligible) or over the wall-clock episode times the trial records
    (``clock="wall"``)."""
    if clock not in CLOCKS:
        raise ValueError(f"clock {clock!r}: allowed {' | '.join(CLOCKS)}")
    start = time.process_time()
    res = run_trial(cfg, trial)
    cpu = time.process_time() - start
    seconds = cpu if clock == "process" else float(res.episodes["seconds"].sum())
    return cfg.budget.episodes * cfg.budget.turns / seconds


def warm_up() -> None:
    """Compile every kernel the cases use (a short run of each, through addition and
    integration stages)."""
    for cfg in configs(episodes=2, turns=20_000).values():
        a = cfg.store.adapt
        a.stv_batch, a.target, a.merge_min_added, a.merge_target = 200, 40, 40, 20
        a.merge_every = a.merge_stable_turns = 2000
        run_trial(cfg, 0)


def rounds(episodes: int = 10, turns: int = 100_000, repeats: int = 3, warm: bool = True,
           clock: str = "process") -> dict[str, list[float]]:
    """``{name: [turns per second of each round]}``: ``repeats`` back-to-back rounds of the four
    cases (model2_addition, model2_vqe14, model1_integration, model1_vqe13), in that order."""
    if warm:
        warm_up()
    cfgs = configs(episodes, turns)
    rates: dict[str, list[float]] = {k: [] for k in cfgs}
    for _ in range(max(1, int(repeats))):
        for name, cfg in cfgs.items():
            rates[name].append(turns_per_second(cfg, clock=clock))
    return rates


def cases(episodes: int = 10, turns: int = 100_000, repeats: int = 3, warm: bool = True,
          clock: str = "process") -> dict[str, float]:
    """``{name: turns per second}``: the median over the :func:`rounds`."""
    return {k: float(statistics.median(v))
            for k, v in rounds(episodes, turns, repeats, warm, clock).items()}


def ratios(rates: dict[str, float]) -> dict[str, float]:
    """Each adaptive case's rate over its fixed-store reference's (target >= 0.5)."""
    return {k: rates[k] / rates[ref] for k, ref in PAIRS.items() if k in rates and ref in rates}


def paired_ratios(runs: dict[str, list[float]]) -> dict[str, float]:
    """Median over rounds of each adaptive case's rate over its reference's in the same round
    (a round's two trials run within a second of each other, so the ratio does not see the
    machine's drift from minute to minute, which the medians of the rates do)."""
    return {k: float(statistics.median(a / b for a, b in zip(runs[k], runs[ref], strict=True)))
            for k, ref in PAIRS.items() if k in runs and ref in runs}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.adaptive",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--turns", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--clock", choices=CLOCKS, default="process")
    a = ap.parse_args(argv)
    runs = rounds(a.episodes, a.turns, a.repeats, clock=a.clock)
    rates = {k: float(statistics.median(v)) for k, v in runs.items()}
    print(json.dumps({"turns_per_s": rates, "ratio": ratios(rates),
                      "paired_ratio": paired_ratios(runs)}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
