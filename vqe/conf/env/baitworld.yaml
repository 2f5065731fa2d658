# Bait world (thesis 4.3, 2.8): Model I's agent with k bait areas -> 2k dimensions (docs/model.md §3.5).
name: baitworld
n_actions: 3
n_baits: 2
