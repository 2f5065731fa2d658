# @package _global_
# Thesis 5.3, Fig. 5.6 (docs/model.md §8): Model I with the 20 x 20 VQE lattice rotated about the
# centre of the observation space, 0 .. 90 degrees in steps of 5.
defaults:
  - override /env: model1
  - override /store: vqe

experiment: ch5_m1_rotation
budgets:
  thesis:
    episodes: 20
    turns: 100000
    trials: 10
    grid:
      store.angle: range(0,95,5)  # 0, 5, ..., 90
  quick:
    episodes: 10
    turns: 50000
    trials: 3
    grid:
      store.angle: range(0,105,15)  # 0, 15, ..., 90
store:
  n: 20
