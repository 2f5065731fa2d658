"""Hydra shells of the vqe sweep driver: ``hydra/sweeper=vqe`` and ``hydra/launcher=vqe``.

Hydra only instantiates plugins that live under ``hydra_plugins``; the logic lives in
``vqe.sweep.hydra_launch``. Kept import-light: Hydra imports every plugin module at start-up.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.utils import JobReturn
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig


class VQESweeper(BasicSweeper):
    """Hydra's cartesian sweeper over ``hydra.sweeper.params`` (the selected budget's grid,
    conf/config.yaml) and the command line, handing every job to the launcher in one batch
    (the vqe launcher composes thousands of jobs at once, vqe.sweep.compose)."""

    def __init__(self, max_batch_size: int | None = None, params: dict | None = None,
                 quick_params: dict | None = None) -> None:
        if quick_params:
            from vqe.config import ConfigError

            raise ConfigError("hydra.sweeper.quick_params: the quick grid is now "
                              "budgets.quick.grid (docs/sweeps.md)")
        super().__init__(max_batch_size=None, params=params)

    def sweep(self, arguments: list[str]) -> Any:
        from vqe.sweep.hydra_launch import job_overrides

        assert self.config is not None and self.launcher is not None
        batch = job_overrides(self.hydra_context.config_loader, dict(self.params or {}),
                              arguments)
        return [self.launcher.launch(batch, initial_job_idx=0)]


class VQELauncher(Launcher):
    """Hands each batch of jobs to ``vqe.sweep.run_sweep``: every job at once from the vqe
    sweeper, a batch at a time from another (basic with max_batch_size, optuna, ...)."""

    def __init__(self, trial_fn: str = "vqe.trial:run_trial") -> None:
        self.trial_fn = trial_fn
        self.config: DictConfig | None = None
        self.hydra_context: HydraContext | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction,
              config: DictConfig) -> None:
        self.hydra_context = hydra_context
        self.config = config

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
               ) -> Sequence[JobReturn]:
        from vqe.sweep.hydra_launch import launch

        assert self.config is not None and self.hydra_context is not None
        return launch(self.hydra_context.config_loader, self.config, job_overrides,
                      self.trial_fn, initial_job_idx)
