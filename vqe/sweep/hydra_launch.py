"""What ``python -m vqe -m ...`` does between Hydra's parsing and the sweep driver.

1. the sweeper (``hydra/sweeper=vqe``, the default) turns ``hydra.sweeper.params`` (the selected
   budget's grid, ``budgets.<name>.grid``) and the command line's overrides (which win, key by
   key) into one cartesian batch of jobs, as Hydra's basic sweeper does, and hands the launcher
   all of them at once. Any other sweeper (``basic``, ``optuna``, ...) reads the same standard
   ``hydra.sweeper.params`` and hands over its jobs one batch at a time;
2. the launcher composes and validates every job of a batch before anything is written, so a bad
   value in any point stops the sweep with one line and no files;
3. it then saves the sweep's config under ``hydra.sweep.dir`` and, while the points run, each
   job's ``.hydra/config.yaml`` (the job's resolved configuration) and ``overrides.yaml`` under
   its subdir; it runs the points (recorded ones run nothing: a batch of a resumed study is
   read back from the records) and returns each job's :func:`objective`, the value an
   optimizing sweeper reads.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

import pyarrow.compute as pc
import yaml
from omegaconf import DictConfig, OmegaConf

from vqe.config import to_dict
from vqe.records.atomic import temp_path
from vqe.records.parquet import CorruptRecord, read_point
from vqe.records.paths import RecordPaths
from vqe.records.schema import STATUS_OK
from vqe.sweep.compose import compose_points
from vqe.sweep.driver import SweepFailed, SweepSummary, run_sweep
from vqe.sweep.points import Point
from vqe.sweep.preflight import UnusableEnvironment

JOB_NUM = "${hydra.job.num}"  # conf/hydra/output/vqe.yaml's job subdir


def job_overrides(loader, params: dict, arguments: Sequence[str]) -> list[list[str]]:
    """Every job's override list: the product of the sweep's values (``params``: Hydra sweep
    syntax per key), the command line's ``arguments`` last, winning key by key."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    lines = [f"{k}={v}" for k, v in params.items()] + list(arguments)
    overrides = OverridesParser.create(config_loader=loader).parse_overrides(lines)
    return BasicSweeper.split_arguments(overrides, None)[0]


def report(summary: SweepSummary) -> None:
    """The summary lines, on stderr."""
    for line in summary.lines():
        print(line, file=sys.stderr)


def objective(point: Point) -> float | None:
    """The point's value to an optimizing sweeper (``hydra/sweeper=optuna``, maximize it): the
    mean reward per episode over its ok trials and all their episodes, read from its records
    (the height of the mean learning curve). None if no trial is ok (refused, failed) or the
    trial function records no rewards (ch3_nn's benchmark)."""
    file = RecordPaths.of(point.cfg.results_dir).point(point.experiment, point.run_key)
    try:
        table = read_point(file, point.run_key, point.params)
    except (FileNotFoundError, CorruptRecord):
        return None
    if "rewards" not in table.column_names:
        return None
    ok = table.filter(pc.equal(table.column("status"), STATUS_OK))
    rewards = ok.column("rewards").drop_null()
    if len(rewards) == 0:
        return None
    return float(pc.mean(rewards).as_py())


def _job_dirs(loader, config: DictConfig, jobs: Sequence[Sequence[str]],
              first: int) -> list[Path]:
    """Each job's output folder, ``hydra.sweep.dir / hydra.sweep.subdir`` with the job's number
    (``initial_job_idx`` + its index), as Hydra's own launchers name it. The default subdir (the
    job number) costs nothing; any other is resolved from the job's composed config."""
    from omegaconf import open_dict

    sweep_dir = Path(str(config.hydra.sweep.dir))
    raw = OmegaConf.to_container(config.hydra.sweep, resolve=False).get("subdir")
    out = []
    for i, job in enumerate(jobs):
        num = first + i
        if raw == JOB_NUM:
            out.append(sweep_dir / str(num))
            continue
        cfg = loader.load_sweep_config(config, list(job))
        with open_dict(cfg):
            cfg.hydra.job.num = num
            cfg.hydra.job.id = str(num)
        out.append(sweep_dir / str(OmegaConf.select(cfg, "hydra.sweep.subdir")))
    return out


def _dump(data) -> bytes:
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's emitter where built
    return yaml.dump(data, Dumper=dumper, sort_keys=False, default_flow_style=False).encode()


def _write(path: Path, data: bytes) -> None:
    """Write to a temporary name, then rename: a killed sweep leaves no half file under the
    final name. No fsync (unlike the records): these are Hydra's per-job notes, not records,
    and thousands of fsyncs would cost seconds."""
    tmp = temp_path(path)
    tmp.write_bytes(data)
    os.replace(tmp, path)


def save_job_files(points: Sequence[Point], dirs: Sequence[Path]) -> None:
    """``<job dir>/.hydra/config.yaml`` (the job's resolved configuration: every key the trial
    got) and ``overrides.yaml`` (its override lines), as Hydra keeps them for each job."""
    for p, folder in zip(points, dirs, strict=True):
        hydra_dir = folder / ".hydra"
        hydra_dir.mkdir(parents=True, exist_ok=True)
        _write(hydra_dir / "config.yaml", _dump(to_dict(p.cfg)))
        _write(hydra_dir / "overrides.yaml", _dump(list(p.overrides)))


class JobFiles(threading.Thread):
    """:func:`save_job_files` beside the sweep (a few milliseconds a job: seconds for a thesis
    grid, spent while the first trials run); :meth:`finish` waits and re-raises its error."""

    def __init__(self, points: Sequence[Point], dirs: Sequence[Path]) -> None:
        super().__init__(name="vqe-job-files", daemon=True)
        self.points, self.dirs = points, dirs
        self.error: OSError | None = None
        self.start()

    def run(self) -> None:
        try:
            save_job_files(self.points, self.dirs)
        except OSError as err:  # a full disk: told like the records' faults
            self.error = err

    def finish(self) -> None:
        self.join()
        if self.error is not None:
            raise self.error


def launch(loader, config: DictConfig, jobs: Sequence[Sequence[str]], trial_fn: str,
           initial_job_idx: int = 0) -> list:
    """Compose + validate a batch of jobs, save the sweep's and each job's config, run the
    sweep; one JobReturn per job (its return value: :func:`objective`)."""
    from hydra.core.utils import JobReturn, JobStatus

    points = compose_points(loader, config, jobs, trial_fn)
    sweep_dir = Path(str(config.hydra.sweep.dir))
    dirs = _job_dirs(loader, config, jobs, initial_job_idx)
    try:
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(config, sweep_dir / "multirun.yaml")
        with open(sweep_dir / "points.tsv", "a") as f:  # batches add their lines
            f.write("".join(f"{d.name}\t{p.run_key}\t{' '.join(p.overrides)}\n"
                            for d, p in zip(dirs, points, strict=True)))
        job_files = JobFiles(points, dirs)
        summary = run_sweep(points, trial_fn=trial_fn)
        job_files.finish()
    except OSError as err:  # EnvironmentFault, or a disk filling up: one line (vqe.app)
        raise UnusableEnvironment(err) from err
    report(summary)
    if not summary.success:
        raise SweepFailed(summary)
    returns = []
    for p, folder in zip(points, dirs, strict=True):
        ret = JobReturn(overrides=list(p.overrides), working_dir=str(folder))
        ret.status = JobStatus.COMPLETED
        ret.return_value = objective(p)
        returns.append(ret)
    return returns
