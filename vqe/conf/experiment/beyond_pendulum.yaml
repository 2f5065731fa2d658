# @package _global_
# Beyond the thesis (issue 15, item 5; docs/gym.md): Pendulum-v1 with 5 torques (3-D, 200 steps,
# never terminates). Tabular Q-learning (alpha 0.1, gamma 0.99, epsilon 0.1, Q values from 0) with
# the Q-Table, VQE with uniform random sites (n^3 of them) and tile coding (8 tilings of store.n
# tiles per dimension, 4096 rows), store.n per dimension: 5..16 (125..4096 states). Records:
# episode_return, steps, terminated per episode. The budgets are full (the chapter beyond: make
# beyond, 30 minutes on 2 cores for the four tasks) and quick (make beyond BEYOND_BUDGET=quick);
# there is no thesis budget. budget.turns is not read by an episodic task (an episode ends at
# termination or the limit).
# The adaptive stores, addition and integration, grouping by LBG and by block counting, one
# point each (store.n is theirs to ignore; target 196 VQEs, first_scope=path: docs/gym.md,
# docs/interpretations.md "Episodic tasks").
defaults:
  - override /env: pendulum
  - override /store: lattice

experiment: beyond_pendulum
budgets:
  thesis:
    refused: "beyond_pendulum has no thesis budget (it is not the thesis's): use budget=full or budget=quick"
  full:
    episodes: 1000
    turns: 1
    trials: 10
    grid:
      store: lattice,vqe,tiles,addition,integration
      store.adapt.grouping: lbg,blocks
      store.n: 5,8,12,16
  quick:
    episodes: 100
    turns: 1
    trials: 2
    grid:
      store: lattice,vqe,tiles,addition,integration
      store.adapt.grouping: lbg,blocks
      store.n: 5,12
learner:
  alpha: 0.1
  gamma: 0.99
  epsilon: 0.1
  q_init: 0.0
store:
  adapt:
    first_scope: path  # every run of a voting episode (the thesis's final run alone adds ~nothing here)
  arrangement: random
