"""Where records live under ``results_dir`` (docs/design.md, "Record layout").

- ``runs/experiment=<id>/<run_key>.parquet``: the rows of one sweep point (hive-partitioned);
- ``runs/experiment=<id>/.locks/<run_key>.lock``: the point's file lock (driver coordination);
- ``runs/experiment=<id>/.corrupt/``: unreadable point files, moved aside and recomputed;
- ``snapshots/experiment=<id>/<run_key>/trial-<k>.npz``: the value store at the end of trial k;
- ``mlflow.db`` (default MLflow store), ``mlartifacts/`` (its artifacts), ``.mlflow.lock``;
- ``hydra/``: Hydra's logs and composed configs of each invocation.

Dot-prefixed names are hidden from Parquet dataset readers (pyarrow ignores ``.`` and ``_``).
An experiment id and a run key are each one part of a path under the root: anything else (a
separator, ``..``) is an error here too, though composition already refuses such an
experiment name (vqe.validation).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path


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

    def runs(self, experiment: str) -> Path:
        return self.root / "runs" / f"experiment={self._part(experiment, 'experiment')}"

    def point(self, experiment: str, run_key: str) -> Path:
        return self.runs(experiment) / f"{self._part(run_key, 'run_key')}.parquet"

    def lock(self, experiment: str, run_key: str) -> Path:
        return self.runs(experiment) / ".locks" / f"{self._part(run_key, 'run_key')}.lock"

    def corrupt(self, experiment: str) -> Path:
        return self.runs(experiment) / ".corrupt"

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
