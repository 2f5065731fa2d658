# Hydra's basic (cartesian) sweeper plus one rule: when the composed budget is `quick`,
# `quick_params` replaces the entries of `params` with the same key (a coarser grid).
# Command-line sweeps override both, key by key.
_target_: hydra_plugins.vqe_sweep.vqe_sweep.VQESweeper
max_batch_size: null
params: null
quick_params: null
