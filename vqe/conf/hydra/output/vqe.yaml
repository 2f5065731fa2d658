# @package hydra
# Hydra's own files (logs, the composed config of each invocation) go under results_dir, never
# into the current directory. Timestamps name log folders only; records are keyed by run_key.
run:
  dir: ${results_dir}/hydra/run/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${results_dir}/hydra/multirun/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
