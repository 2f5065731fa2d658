# @package _global_
# Thesis 5.4, Fig. 5.15 (docs/model.md §8): Model II with 4 actions at action angle 45 degrees, the VQE
# lattice rotated all the way round, 0 .. 360 degrees in steps of 5, n in {10, 20}.
defaults:
  - override /env: model2
  - override /store: vqe

experiment: ch5_m2_rotation360
budgets:
  thesis:
    episodes: 20
    turns: 100000
    trials: 10
    grid:
      store.n: 10,20
      store.angle: range(0,365,5)  # 0, 5, ..., 360
  quick:
    episodes: 10
    turns: 50000
    trials: 3
    grid:
      store.n: 10
      store.angle: range(0,375,15)  # 0, 15, ..., 360
env:
  n_actions: 4
  action_angle: 45.0
