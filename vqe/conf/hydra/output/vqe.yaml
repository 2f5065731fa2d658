# @package hydra
# Hydra's own files (logs, the composed config of each invocation) go under results_dir, never
# into the current directory. Timestamps name log folders only; records are keyed by run_key.
# Microseconds (%f): two sweeps started within one second (a resumed one, another sweeper over
# the same records) keep their own job folders and points.tsv.
run:
  dir: ${results_dir}/hydra/run/${now:%Y-%m-%d_%H-%M-%S-%f}
sweep:
  dir: ${results_dir}/hydra/multirun/${now:%Y-%m-%d_%H-%M-%S-%f}
  subdir: ${hydra.job.num}
job:
  chdir: false
