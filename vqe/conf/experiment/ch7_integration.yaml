# @package _global_
# Thesis 7.4, Fig. 7.4 (docs/model.md §8): Model I with a stationary reward area and step lengths drawn
# from [2, 5) per turn (Table 7.4); the 13 x 13 Q-Table, the addition method (169 VQEs) and
# the integration method (addition to 300, then merges down to 169).
defaults:
  - override /env: model1
  - override /store: integration

experiment: ch7_integration
budgets:
  thesis:
    episodes: 160
    turns: 100000
    trials: 10
    grid:
      store: lattice,addition,integration
  quick: {episodes: 3, turns: 30000, trials: 2}  # on the thesis grid
env:
  random_step: true
  step_min: 2.0
  step_max: 5.0
store:
  n: 13  # the compared lattice (store=lattice)
  adapt:
    target: 169  # store=addition stops at 13 x 13; store=integration adds to 300 first
