# Model I "BaitViewWorld" (thesis 4.2.1): state = (distance, angle) to the reward area (docs/model.md §3.2).
name: model1
n_actions: 3
n_baits: 1
