# Addition method of VQEs (thesis chapter 6, docs/model.md §6): learning starts on a temporary
# temp_n x temp_n lattice; state transition vectors (STVs) are grouped every stv_batch STVs
# (Model II: block counting; Model I: LBG) and VQEs are added at the groups' centroids,
# up to `target` VQEs. Readings of the open points: docs/interpretations.md (adaptive methods).
# On the episodic tasks (env=mountaincar|cartpole|acrobot|pendulum|gym) it adapts between episodes
# in the unit box, with store.adapt.grouping, vote, vote_window and temp_max (docs/model.md §6.11).
name: addition
adapt:
  temp_n: 10
  stv_batch: 1000
  blocks: 30
  ratio: 0.8
  target: 196
  lbg_threshold: 0.1
  magnification: 3.0
