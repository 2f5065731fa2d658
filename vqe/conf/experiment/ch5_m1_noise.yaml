# @package _global_
# Thesis 5.3, Fig. 5.3 (docs/model.md §8): Model I with a VQE lattice of n x n sites jittered by
# U(-noise, noise) per coordinate (normalised units), n in {10, 20}, noise 0 .. 0.05.
defaults:
  - override /env: model1
  - override /store: vqe

experiment: ch5_m1_noise
budgets:
  thesis:
    episodes: 20
    turns: 100000
    trials: 10
    grid:
      store.n: 10,20
      store.noise: 0,0.01,0.02,0.03,0.04,0.05
  quick: {episodes: 10, turns: 50000, trials: 3}  # on the thesis grid
