# Hydra's basic (cartesian) sweeper over hydra.sweeper.params (conf/config.yaml: the selected
# budget's grid) and the command line, every job handed to the vqe launcher in one batch.
# Command-line sweeps override the grid key by key.
_target_: hydra_plugins.vqe_sweep.vqe_sweep.VQESweeper
max_batch_size: null
params: null
