# Model II "BugPos" (thesis 4.2.2): state = position, N actions of 5 units (docs/model.md §3.1).
name: model2
n_actions: 4
action_angle: 0.0
