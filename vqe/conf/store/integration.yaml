# Integration method of VQEs (thesis chapter 7, docs/model.md §6.8): the addition method runs until
# merge_min_added (300) VQEs were added (`target` is not used); then every merge_every turns Delaunay
# neighbours with the same, stable greedy action are merged at their midpoint, down to
# merge_target VQEs. Readings of the open points: docs/interpretations.md (adaptive methods).
# On the episodic tasks: merge rounds at episode ends, turns counted as steps (docs/model.md §6.11).
name: integration
adapt:
  temp_n: 10
  stv_batch: 1000
  ratio: 0.8
  lbg_threshold: 0.1
  merge_target: 169
  merge_min_added: 300
  merge_stable_turns: 10000
  merge_every: 10000
