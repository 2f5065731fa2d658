# @package _global_
# Thesis 6.4.3, Figs. 6.23-6.24 (docs/model.md §8): Model I, addition (LBG) vs the 13 x 13 Q-Table, with
# the reward area stationary at the centre (Exp-1) and moving on a circle (Exp-2).
defaults:
  - override /env: model1
  - override /store: addition

experiment: ch6_m1_addition
budgets:
  thesis:
    episodes: 100
    turns: 100000
    trials: 10
    grid:
      env.moving: false,true
      store: addition,lattice
  quick: {episodes: 3, turns: 20000, trials: 2}  # on the thesis grid
store:
  n: 13  # the compared lattice (store=lattice); the addition method stops at 13 x 13 = 169
  adapt:
    target: 169
