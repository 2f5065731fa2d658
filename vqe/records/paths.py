"""Where records live under ``results_dir`` (docs/design.md, "Record layout").

- ``runs/<id>/<run_key>.parquet``: the rows of one sweep point (vqe.records.schema); ``runs/``
  holds nothing else, so a reader given the folder reads point files only (polars refuses a
  folder with other files in it; dask and DuckDB's ``**`` read hidden folders too);
- ``.locks/<id>/<run_key>.lock``: the point's file lock (driver coordination);
- ``.corrupt/<id>/``: unreadable point files and snapshots, moved aside and recomputed;
- ``.tmp/``: point files being written (renamed into ``runs/`` when complete);
- ``snapshots/experiment=<id>/<run_key>/trial-<k>.npz``: the value store at the end of trial k;
- ``mlflow.db`` (default MLflow store), ``mlartifacts/`` (its artifacts), ``.mlflow.lock``;
- ``hydra/``: Hydra's logs and composed configs of each invocation.

``runs/experiment=<id>/`` is the layout of schema versions 1 and 2 (hive-style folder names,
which every reader turned into a second ``experiment`` column): ``python -m
vqe.records.migrate`` moves it. An experiment id and a run key are each one part of a path
under the root: anything else (a separator, ``..``) is an error here too, though composition
already refuses such an experiment name (vqe.validation: letters, digits, ``_.-``, never a
leading dot or an ``=``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

LEGACY_PREFIX = "experiment="  # runs/experiment=<id>/: schema versions 1 and 2


@dataclass(frozen=True)
class RecordPaths:
    """The record layout rooted at an absolute ``results_dir``."""

    root: Path

    @classmethod
    def of(cls, results_dir: str | os.PathLike) -> RecordPaths:
        return cls(Path(os.path.abspath(results_dir)))

    def _part(self, name: str, what: str) -> str:
        """``name`` if it is one path part that stays under the root, else ValueError."""
        if not name or name in (".", "..") or any(
                sep in name for sep in {"/", os.sep, os.altsep or "/", "\0"}):
            raise ValueError(f"{what}={name!r} is not a single path part: records under "
                             f"{self.root} would leave their folder")
        return name

    @property
    def runs_root(self) -> Path:
        """The dataset folder every Parquet reader is given (``results_dir/runs``)."""
        return self.root / "runs"

    def runs(self, experiment: str) -> Path:
        return self.runs_root / self._part(experiment, "experiment")

    def point(self, experiment: str, run_key: str) -> Path:
        return self.runs(experiment) / f"{self._part(run_key, 'run_key')}.parquet"

    def point_files(self) -> list[tuple[str, Path]]:
        """``(experiment, file)`` of every point file, sorted."""
        return [(f.parent.name, f) for f in sorted(self.runs_root.glob("*/*.parquet"))
                if not f.parent.name.startswith(LEGACY_PREFIX)]

    def legacy_runs(self) -> list[Path]:
        """Folders of the layout of schema versions 1 and 2 (``runs/experiment=<id>/``)."""
        return sorted(p for p in self.runs_root.glob(f"{LEGACY_PREFIX}*") if p.is_dir())

    def lock(self, experiment: str, run_key: str) -> Path:
        return (self.root / ".locks" / self._part(experiment, "experiment")
                / f"{self._part(run_key, 'run_key')}.lock")

    def corrupt(self, experiment: str) -> Path:
        return self.root / ".corrupt" / self._part(experiment, "experiment")

    @property
    def temp(self) -> Path:
        """Where point files are written before the rename into ``runs/`` (same filesystem)."""
        return self.root / ".tmp"

    def snapshots(self, experiment: str, run_key: str) -> Path:
        return (self.root / "snapshots" / f"experiment={self._part(experiment, 'experiment')}"
                / self._part(run_key, "run_key"))

    def snapshot(self, experiment: str, run_key: str, trial: int) -> Path:
        return self.snapshots(experiment, run_key) / f"trial-{trial}.npz"

    @property
    def mlflow_db(self) -> Path:
        return self.root / "mlflow.db"

    @property
    def mlflow_artifacts(self) -> Path:
        return self.root / "mlartifacts"

    @property
    def mlflow_lock(self) -> Path:
        return self.root / ".mlflow.lock"

    def default_tracking_uri(self) -> str:
        """``sqlite:////abs/results_dir/mlflow.db`` (MLflow refuses the old file store)."""
        return f"sqlite:///{self.mlflow_db}"
