# @package _global_
# Beyond the thesis (issue 15, item 5; docs/gym.md): MountainCar-v0 (2-D, 3 actions, 200 steps;
# Moore 1990). Tabular Q-learning (alpha 0.1, gamma 0.99, epsilon 0.1, Q values from 0) with the
# Q-Table, the VQE lattice rotated by 30 degrees (thesis chapter 5) and tile coding (8 tilings of
# store.n tiles per dimension, 4096 rows), store.n per dimension: 6..28 (36..784 states). Records:
# episode_return, steps, terminated per episode. The budgets are full (the chapter beyond: make
# beyond, 30 minutes on 2 cores for the four tasks) and quick (make beyond BEYOND_BUDGET=quick);
# there is no thesis budget. budget.turns is not read by an episodic task (an episode ends at
# termination or the limit).
# The adaptive stores, addition and integration, grouping by LBG and by block counting, one
# point each (store.n is theirs to ignore; target 196 VQEs, first_scope=path: docs/gym.md,
# docs/interpretations.md "Episodic tasks").
defaults:
  - override /env: mountaincar
  - override /store: lattice

experiment: beyond_mountaincar
budgets:
  thesis:
    refused: "beyond_mountaincar has no thesis budget (it is not the thesis's): use budget=full or budget=quick"
  full:
    episodes: 5000
    turns: 1
    trials: 10
    grid:
      store: lattice,vqe,tiles,addition,integration
      store.adapt.grouping: lbg,blocks
      store.n: 6,10,14,20,28
  quick:
    episodes: 300
    turns: 1
    trials: 2
    grid:
      store: lattice,vqe,tiles,addition,integration
      store.adapt.grouping: lbg,blocks
      store.n: 10,20
learner:
  alpha: 0.1
  gamma: 0.99
  epsilon: 0.1
  q_init: 0.0
store:
  adapt:
    first_scope: path  # every run of a voting episode (the thesis's final run alone adds ~nothing here)
  angle: 30.0
