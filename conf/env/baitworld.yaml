# Bait world (thesis 4.3, 2.8): Model I's agent with k bait areas -> 2k dimensions (SPEC 3.3).
name: baitworld
n_actions: 3
n_baits: 2
