# Primary config of `python -m vqe`: one run (all its trials) of one configuration.
# Groups: env (the world), store (the value store), learner, budget (thesis | quick).
# An experiment (+experiment=<id>) holds only its differences and its sweep.
defaults:
  - schema
  - env: model2
  - store: lattice
  - learner: default
  - budget: thesis
  - _self_
  # The sweep driver and Hydra's files under results_dir (conf/hydra/, vqe/sweep).
  - override hydra/sweeper: vqe
  - override hydra/launcher: vqe
  - override hydra/output: vqe
  - override hydra/callbacks: vqe
  - override hydra/help: vqe

experiment: adhoc
# Per-budget sizes; experiment files replace these. `budget=quick` picks the quick row,
# `budget.turns=...` / `trials=...` on the command line override either.
budgets:
  thesis: {episodes: 20, turns: 100000, trials: 10}
  quick: {episodes: 3, turns: 5000, trials: 2}
trials: ${budgets.${budget.name}.trials}
seed: 0
results_dir: results
mlflow_uri: ""
