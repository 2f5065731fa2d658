# `python -m vqe --help`
app_name: vqe
header: |
  vqe: Q-learning with Voronoi Q-value Elements (a reproduction of the VQE thesis).

  (`vqe` and `python -m vqe` are the same command; tab completion: eval "$$(vqe -sc install=bash)")
  One configuration, all its trials:   vqe store=vqe store.n=20 trials=3
  A thesis experiment's sweep:          vqe -m experiment=ch5_m2_rotation
  ... at the reduced budget and grid:  vqe -m experiment=ch5_m2_rotation budget=quick
  ... narrowed / extended:             vqe -m experiment=ch5_m2_noise store.n=10,20
  ... with another Hydra sweeper:      ... hydra/sweeper=optuna (docs/sweeps.md)
  ... on a Dask cluster:               ... launcher.backend=dask launcher.address=tcp://HOST:8786
  A Gymnasium task (docs/gym.md):      vqe env=mountaincar store=tiles budget.episodes=500
  ... any registered id:               vqe env=gym env.id=CartPole-v1 env.obs_low=[...] env.obs_high=[...]
  Records: <results_dir>/runs (Parquet), snapshots/, mlflow.db (make ui).
  Exit status: 0 ok; 1 some trials failed (recorded); 2 configuration error (nothing written);
    3 the machine is not usable (results_dir not a writable folder, disk full, no Dask scheduler
    or tracking server answering, MLflow store unusable: python -m vqe.records.rebuild DIR);
    130 Ctrl-C, 143 SIGTERM (finished trials kept: run the same command to resume).
footer: |
  Experiments (experiment=<id>, or +experiment=<id>): conf/experiment/ (vqe/conf/ when
  installed). Use --hydra-help for Hydra's own flags.
template: |
  ${hydra.help.header}
  == Configuration groups ==
  $APP_CONFIG_GROUPS

  == Config (override any key: key=value; sweep with -m key=a,b) ==
  $CONFIG

  ${hydra.help.footer}
