# @package _global_
# Thesis 2.8.1 (docs/model.md §8, ch2_qblock, issue 5): the curse of dimensionality. The bait world
# with k = 1 .. 20 bait areas (2k = 2 .. 40 dimensions), lattice n = 10 per dimension, learned
# with the dense Q-Table (store=lattice) and with Q-Block (cells created on first visit).
# A Q-Table needing more than store.memory_budget (4 GiB: n^2k x 3 actions x 8 bytes, so up to
# k = 4, 10^8 cells, 2.4 GB) is recorded as refused with the bytes it needed, not run.
# Claim C1: Q-Block takes about twice the Q-Table's time (compare `seconds` where both ran).
# Budget: 5 episodes x 10^5 turns (pinned), 10 trials; 2 x 20 = 40 points.
# Quick: k in {1, 2, 3, 5, 20} (k = 5 is the first refusal), 2 x 5000 turns, 2 trials.
defaults:
  - override /env: baitworld
  - override /store: lattice

experiment: ch2_qblock
budgets:
  thesis:
    episodes: 5
    turns: 100000
    trials: 10
    grid:  # 2 x 20 = 40 points
      store: lattice,qblock
      env.n_baits: range(1,21)
  quick:
    episodes: 2
    turns: 5000
    trials: 2
    grid:  # 2 x 5 = 10 points
      store: lattice,qblock
      env.n_baits: 1,2,3,5,20
store:
  n: 10
