# @package _global_
# Thesis 6.3.4, Figs. 6.11-6.14 (docs/model.md §8): Model II, addition (block counting) vs the 14 x 14
# Q-Table, for 3, 4, 6 and 7 actions. Table 6.2's ratio of the minimum distance per N:
# 3 -> 0.5, 4 -> 0.5, 6 -> 1.0, 7 -> 0.5..1.2 (0.8 taken, inside the stated range).
defaults:
  - override /env: model2
  - override /store: addition

experiment: ch6_m2_addition
budgets:
  thesis:
    episodes: 50
    turns: 200000
    trials: 10
    grid:
      env.n_actions: 3,4,6,7
      store: addition,lattice
  quick: {episodes: 3, turns: 50000, trials: 2}  # thesis grid; the first stage needs ~1000 rewards
store:
  n: 14  # the compared lattice (store=lattice); the addition method stops at 14 x 14 = 196
  adapt:
    target: 196
    ratio_by_actions: {"3": 0.5, "4": 0.5, "6": 1.0, "7": 0.8}
