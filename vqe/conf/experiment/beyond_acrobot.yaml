# @package _global_
# Beyond the thesis (issue 15, item 5; docs/gym.md): Acrobot-v1 (6-D, 3 actions, 500 steps; Sutton
# 1996). Tabular Q-learning (alpha 0.1, gamma 0.99, epsilon 0.1, Q values from 0) with the Q-Table,
# VQE with uniform random sites (n^6 of them) and tile coding (8 tilings of store.n tiles per
# dimension, 4096 rows), store.n per dimension: 2..5 (64..15625 states). Records: episode_return,
# steps, terminated per episode. The budgets are full (the chapter beyond: make beyond, 30 minutes
# on 2 cores for the four tasks) and quick (make beyond BEYOND_BUDGET=quick); there is no thesis
# budget. budget.turns is not read by an episodic task (an episode ends at termination or the
# limit).
# The adaptive stores, addition and integration, grouping by LBG and by block counting, one
# point each (store.n is theirs to ignore; target 196 VQEs, first_scope=path: docs/gym.md,
# docs/interpretations.md "Episodic tasks").
defaults:
  - override /env: acrobot
  - override /store: lattice

experiment: beyond_acrobot
budgets:
  thesis:
    refused: "beyond_acrobot has no thesis budget (it is not the thesis's): use budget=full or budget=quick"
  full:
    episodes: 1000
    turns: 1
    trials: 10
    grid:
      store: lattice,vqe,tiles,addition,integration
      store.adapt.grouping: lbg,blocks
      store.n: 2,3,4,5
  quick:
    episodes: 100
    turns: 1
    trials: 2
    grid:
      store: lattice,vqe,tiles,addition,integration
      store.adapt.grouping: lbg,blocks
      store.n: 2,4
learner:
  alpha: 0.1
  gamma: 0.99
  epsilon: 0.1
  q_init: 0.0
store:
  adapt:
    first_scope: path  # every run of a voting episode (the thesis's final run alone adds ~nothing here)
  arrangement: random
