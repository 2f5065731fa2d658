# @package _global_
# Thesis 5.4, Fig. 5.10 (docs/model.md §8): Model II with 4 actions and a VQE lattice of n x n sites
# jittered by U(-noise, noise) per coordinate (arena units), n in {10, 20}, noise 0 .. 5.
defaults:
  - override /env: model2
  - override /store: vqe

experiment: ch5_m2_noise
budgets:
  thesis:
    episodes: 20
    turns: 100000
    trials: 10
    grid:
      store.n: 10,20
      store.noise: 0,1,2,3,4,5
  quick: {episodes: 10, turns: 50000, trials: 3}  # on the thesis grid
env:
  n_actions: 4
