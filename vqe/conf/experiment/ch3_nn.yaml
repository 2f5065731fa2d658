# @package _global_
# Thesis 3.3 (docs/model.md §8, ch3_nn, issue 5): the nearest-site search methods behind the VQE store
# (brute force, scipy's k-d tree for the MD-tree, the project's grid index, LSH, and
# the k-d tree's (1 + eps)-approximate search for ANN), each on site
# sets like those the runs make (lattice, rotated, jittered, grown by radius) and uniform ones,
# 10^2 .. 10^5 sites, 2 .. 40 dimensions, queries uniform in the cube or near a site.
# One point = one method on one site set: build time, query time per query, bytes, recall
# (vqe.nn.bench.run_point; columns in docs/nn.md). No learning: episodes/turns are unused (1).
# Thesis grid: 5 x 5 x 4 x 7 x 2 = 1400 points, 3 trials (site sets) each; resident memory is
# measured in a child process on trial 0 of every point. Timing repeats (at most 5) stop once
# they took nn.time_budget seconds: a batch of 1000 queries at 10^5 sites in 40-D takes
# seconds, and five of them would make the grid a day's work. Quick: 5 x 3 x 2 x 2 = 60 points.
# protocol: median (the shipped records' protocol) or min (docs/nn.md, "Timing protocol"). The
# thesis row takes min with the precision rule (issue 17 item 3): 200 queries, CPU-time minimum
# of up to 5 runs, a series stopped once two runs agree within 5 % or it took 0.25 s; as
# precise as the shipped median protocol (docs/nn.md) at about a fifth of the time. A different
# protocol is a different run key: the thesis row's 1400 points were rerun under it (902 s).
# Needs the `nn` group in the schema (vqe/nn/config.py: NNConfig).
experiment: ch3_nn
budgets:
  thesis:
    episodes: 1
    turns: 1
    trials: 3
    queries: 200
    repeats: 5
    time_budget: 0.25
    rss_trials: 1
    protocol: min
    precision: 0.05
    # the last key varies fastest: the methods of one site set and query kind are adjacent,
    # so a worker reuses the site set and brute force's exact answers (vqe.nn.bench caches)
    grid:
      nn.arrangement: lattice,rotated,jittered,radius,uniform
      nn.n_sites: 100,1000,10000,100000
      nn.dims: 2,4,8,16,24,32,40
      nn.query_kind: uniform,near
      nn.method: brute,kdtree,grid,lsh,ann
  quick:
    episodes: 1
    turns: 1
    trials: 1
    queries: 200
    repeats: 3
    time_budget: 0.0
    rss_trials: 0
    protocol: median
    precision: 0.0
    grid:
      nn.arrangement: lattice,radius,uniform
      nn.n_sites: 100,1000
      nn.dims: 2,8
      nn.query_kind: uniform
      nn.method: brute,kdtree,grid,lsh,ann
nn:
  queries: ${budgets.${budget.name}.queries}
  repeats: ${budgets.${budget.name}.repeats}
  time_budget: ${budgets.${budget.name}.time_budget}
  rss_trials: ${budgets.${budget.name}.rss_trials}
  protocol: ${budgets.${budget.name}.protocol}
  precision: ${budgets.${budget.name}.precision}

hydra:
  launcher:
    trial_fn: vqe.nn.bench:run_trial  # one row per trial as a one-episode TrialResult
