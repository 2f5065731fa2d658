# The sweep driver (vqe.sweep): receives every sweep point at once, expands points x trials,
# skips what results_dir already holds, fans out over launcher.backend (loky | dask | serial),
# and writes Parquet, snapshots and MLflow from this process only.
_target_: hydra_plugins.vqe_sweep.vqe_sweep.VQELauncher
# module:function with run_trial's contract (cfg, trial) -> TrialResult; for tests and
# alternative trial implementations. Not part of run_key.
trial_fn: vqe.trial:run_trial
