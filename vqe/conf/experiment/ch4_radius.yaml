# @package _global_
# Thesis 4.4, Figs. 4.11-4.12 (docs/model.md §8): the 4-D bait world learned with VQE with radius r
# (a new site wherever the nearest is farther than r, in normalised units). The thesis compares
# each r with the 15 x 15 lattice: that reference is ch4_lattice's store.n=15 point (same
# budget, same seeds), so it is not repeated here.
defaults:
  - override /env: baitworld
  - override /store: radius

experiment: ch4_radius
budgets:
  thesis:
    episodes: 400
    turns: 100000
    trials: 10
    grid:
      store.radius: 0.03,0.04,0.044,0.045,0.05,0.053,0.06,0.07,0.075,0.08,0.085,0.09
  quick:
    episodes: 20
    turns: 50000
    trials: 3
    grid:
      store.radius: 0.03,0.045,0.06,0.09
env:
  n_baits: 2
