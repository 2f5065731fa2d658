"""What ``python -m vqe -m ...`` does between Hydra's parsing and the sweep driver.

1. the sweeper turns ``hydra.sweeper.params`` (replaced key by key by ``quick_params`` when the
   budget is ``quick``) and the command line's overrides (which win, key by key) into one
   cartesian batch of jobs, as Hydra's basic sweeper does;
2. the launcher composes and validates every job before anything is written, so a bad value in
   any point stops the sweep with one line and no files;
3. it then saves the sweep's config under ``hydra.sweep.dir`` and runs the points.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from vqe.sweep.compose import compose_points
from vqe.sweep.driver import SweepFailed, SweepSummary, run_sweep
from vqe.sweep.preflight import UnusableEnvironment


def job_overrides(loader, config: DictConfig, params: dict, quick_params: dict,
                  arguments: list[str]) -> list[list[str]]:
    """Every job's override list: the product of the sweep's values, command line last."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    if OmegaConf.select(config, "budget.name") == "quick":
        params = {**params, **quick_params}
    lines = [f"{k}={v}" for k, v in params.items()] + list(arguments)
    overrides = OverridesParser.create(config_loader=loader).parse_overrides(lines)
    return BasicSweeper.split_arguments(overrides, None)[0]


def report(summary: SweepSummary) -> None:
    """The summary lines, on stderr."""
    for line in summary.lines():
        print(line, file=sys.stderr)


def launch(loader, config: DictConfig, jobs: Sequence[Sequence[str]], trial_fn: str) -> list:
    """Compose + validate all jobs, save the sweep config, run the sweep; JobReturn per job."""
    from hydra.core.utils import JobReturn, JobStatus

    points = compose_points(loader, config, jobs, trial_fn)
    sweep_dir = Path(str(config.hydra.sweep.dir))
    try:
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(config, sweep_dir / "multirun.yaml")
        (sweep_dir / "points.tsv").write_text(
            "".join(f"{p.run_key}\t{' '.join(p.overrides)}\n" for p in points))
        summary = run_sweep(points, trial_fn=trial_fn)
    except OSError as err:  # EnvironmentFault, or a disk filling up: one line (vqe.app)
        raise UnusableEnvironment(err) from err
    report(summary)
    if not summary.success:
        raise SweepFailed(summary)
    returns = []
    for p in points:
        ret = JobReturn(overrides=list(p.overrides), working_dir=str(sweep_dir))
        ret.status = JobStatus.COMPLETED
        ret.return_value = p.run_key
        returns.append(ret)
    return returns
