# @package _global_
# Thesis 4.4, Figs. 4.9-4.10 (docs/model.md §8): the 4-D bait world (2 bait areas) learned with a dense
# Q-Table of n^4 cells, n in {10, 15} (15^4 = 50,625 cells: the thesis's "50,000 states").
# Budget: 400 episodes x 10^5 turns, the text's figure (Table 4.1 says 10^6; docs/model.md §8).
defaults:
  - override /env: baitworld
  - override /store: lattice

experiment: ch4_lattice
budgets:
  thesis:
    episodes: 400
    turns: 100000
    trials: 10
    grid:
      store.n: 10,15
  quick: {episodes: 20, turns: 50000, trials: 3}  # on the thesis grid
env:
  n_baits: 2
