# @package _global_
# Beyond the thesis (issue 15, item 5; docs/gym.md): CartPole-v1 (4-D, 2 actions, 500 steps; Barto
# et al. 1983), velocities in +-3 m/s, +-3.5 rad/s. Tabular Q-learning (alpha 0.1, gamma 0.99,
# epsilon 0.1, Q values from 0) with the Q-Table, VQE with uniform random sites (n^4 of them) and
# tile coding (8 tilings of store.n tiles per dimension, 4096 rows), store.n per dimension: 3..9
# (81..6561 states). Records: episode_return, steps, terminated per episode. The budgets are full
# (the chapter beyond: make beyond, 30 minutes on 2 cores for the four tasks) and quick (make beyond
# BEYOND_BUDGET=quick); there is no thesis budget. budget.turns is not read by an episodic task (an
# episode ends at termination or the limit).
# The adaptive stores, addition and integration, grouping by LBG and by block counting, one
# point each (store.n is theirs to ignore; target 196 VQEs, first_scope=path: docs/gym.md,
# docs/interpretations.md "Episodic tasks").
defaults:
  - override /env: cartpole
  - override /store: lattice

experiment: beyond_cartpole
budgets:
  thesis:
    refused: "beyond_cartpole has no thesis budget (it is not the thesis's): use budget=full or budget=quick"
  full:
    episodes: 2000
    turns: 1
    trials: 10
    grid:
      store: lattice,vqe,tiles,addition,integration
      store.adapt.grouping: lbg,blocks
      store.n: 3,5,7,9
  quick:
    episodes: 200
    turns: 1
    trials: 2
    grid:
      store: lattice,vqe,tiles,addition,integration
      store.adapt.grouping: lbg,blocks
      store.n: 3,7
learner:
  alpha: 0.1
  gamma: 0.99
  epsilon: 0.1
  q_init: 0.0
store:
  adapt:
    first_scope: path  # every run of a voting episode (the thesis's final run alone adds ~nothing here)
  arrangement: random
