# @package _global_
# Thesis 5.4, Figs. 5.13-5.14 (docs/model.md §8): Model II, the VQE lattice rotated by store.angle and
# the N action directions rotated by env.action_angle, both 0 .. 90 degrees in steps of 5,
# n in {10, 20}, N in {3, 4, 6}: 2 x 19 x 19 x 3 = 2166 points.
# Quick grid: n = 10, lattice angle every 15 degrees, action angle 0 and 45 (42 points); the
# angle differences 0 .. 90 in steps of 15 still hold the thesis's optima (30, 45, 60).
defaults:
  - override /env: model2
  - override /store: vqe

experiment: ch5_m2_rotation
budgets:
  thesis:
    episodes: 20
    turns: 100000
    trials: 10
    grid:  # 2 x 19 x 19 x 3 = 2166 points
      store.n: 10,20
      store.angle: range(0,95,5)
      env.action_angle: range(0,95,5)
      env.n_actions: 3,4,6
  quick:
    episodes: 10
    turns: 50000
    trials: 3
    grid:  # 1 x 7 x 2 x 3 = 42 points
      store.n: 10
      store.angle: range(0,105,15)
      env.action_angle: 0,45
      env.n_actions: 3,4,6
