# Primary config of `python -m vqe`: one run (all its trials) of one configuration.
# Groups: env (the world), store (the value store), learner, budget (thesis | quick).
# An experiment (experiment=<id>, or +experiment=<id>) holds only its differences and its grids.
defaults:
  - schema
  - env: model2
  - store: lattice
  - learner: default
  - budget: thesis
  - _self_
  - experiment: null  # conf/experiment/<id>.yaml; none: an ad-hoc run (experiment: adhoc)
  # The sweep driver and Hydra's files under results_dir (conf/hydra/, vqe/sweep).
  - override hydra/sweeper: vqe
  - override hydra/launcher: vqe
  - override hydra/output: vqe
  - override hydra/callbacks: vqe
  - override hydra/help: vqe

experiment: adhoc
# Per-budget sizes and sweep grids; experiment files replace these. `budget=quick` picks the
# quick row, `budget.turns=...` / `trials=...` on the command line override either. A grid is
# Hydra sweep syntax per key ({store.n: "10,20"}); the quick grid is the thesis one unless the
# experiment gives its own (whole: every key of the thesis grid, coarser where it is large).
budgets:
  thesis: {episodes: 20, turns: 100000, trials: 10, grid: {}}
  quick: {episodes: 3, turns: 5000, trials: 2, grid: "${budgets.thesis.grid}"}
trials: ${budgets.${budget.name}.trials}
seed: 0
results_dir: results
mlflow_uri: ""

# The selected budget's grid is the sweep, for any sweeper: vqe (the default), basic, optuna...
# Command-line sweeps (-m store.n=10,20) override it key by key.
hydra:
  sweeper:
    params: ${budgets.${oc.select:budget.name,thesis}.grid}
