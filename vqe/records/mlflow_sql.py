"""Many finished MLflow child runs in one database transaction: the bulk path of
:mod:`vqe.records.tracking` for SQL stores (the default ``sqlite:///.../mlflow.db``).

Through ``MlflowClient`` a child run costs about 40 ms of the driver's CPU: create_run,
log_batch, log_artifacts (which looks the run up again) and set_terminated each open a
session, run SQLAlchemy ORM work and commit. Here the rows MLflow's own ``SqlAlchemyStore``
writes for those calls (``runs``, ``tags``, ``params``, ``metrics``, ``latest_metrics``: the
same models, defaults and value sanitising, mirrored from ``SqlAlchemyStore.create_run`` /
``log_batch`` of the pinned mlflow) are inserted for a whole batch of points by one
executemany per table, in one transaction, through the store's own session maker. The runs
appear terminated and complete at once or not at all, so a driver killed mid-batch leaves no
half-logged run. Reading them back is plain MLflow: tests/test_records_mlflow.py checks the
round trip through ``search_runs``, ``get_metric_history`` and the artifacts. An HTTP tracking
server keeps the client calls (its store is not ours to write).
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field
from pathlib import Path

ARTIFACTS = "artifacts"  # SqlAlchemyStore.ARTIFACTS_FOLDER_NAME


@dataclass
class ChildRun:
    """One terminated run and everything logged to it (artifacts are files, written first)."""

    experiment_id: str
    name: str
    status: str  # FINISHED | FAILED
    start_ms: int
    end_ms: int
    tags: dict[str, str]
    params: dict[str, str]
    metrics: list[tuple[str, float, int]]  # (key, value, step), logged at end_ms
    run_id: str = field(default_factory=lambda: uuid.uuid4().hex)
    artifact_uri: str = ""


def is_sql_store(client) -> bool:
    """True if ``client`` talks to a database directly (not to a tracking server)."""
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    return isinstance(client._tracking_client.store, SqlAlchemyStore)


def artifact_uri(experiment_location: str, run_id: str) -> str:
    """The run's artifact URI, as SqlAlchemyStore.create_run derives it."""
    from mlflow.utils.uri import append_to_uri_path

    return append_to_uri_path(experiment_location, run_id, ARTIFACTS)


def _put(folder: Path, files: dict[str, bytes | Path]) -> None:
    import shutil

    for name, data in files.items():
        if isinstance(data, Path):
            shutil.copyfile(data, folder / name)
        else:
            (folder / name).write_bytes(data)


def write_artifacts(uri: str, files: dict[str, bytes | Path], tracking_uri: str) -> None:
    """Put ``files`` (name -> bytes, or a local file to copy) under the artifact ``uri``."""
    import tempfile

    from mlflow.store.artifact.artifact_repository_registry import get_artifact_repository
    from mlflow.utils.file_utils import local_file_uri_to_path

    if uri.startswith("file:"):  # a local folder: write in place, no staging copy
        folder = Path(local_file_uri_to_path(uri))
        folder.mkdir(parents=True, exist_ok=True)
        _put(folder, files)
        return
    with tempfile.TemporaryDirectory(prefix="vqe-artifacts-") as stage:
        _put(Path(stage), files)
        get_artifact_repository(uri, tracking_uri=tracking_uri).log_artifacts(stage)


def insert_runs(client, runs: list[ChildRun]) -> None:
    """Insert ``runs`` (with their tags, params and metrics) in one transaction."""
    from mlflow.entities import LifecycleStage, Metric, Param, RunTag, SourceType
    from mlflow.store.tracking.dbmodels.models import (
        SqlLatestMetric,
        SqlMetric,
        SqlParam,
        SqlRun,
        SqlTag,
    )
    from mlflow.utils.mlflow_tags import MLFLOW_RUN_NAME, MLFLOW_USER
    from mlflow.utils.validation import _validate_batch_log_data
    from sqlalchemy import insert

    store = client._tracking_client.store
    run_rows, tag_rows, param_rows, metric_rows, latest_rows = [], [], [], [], []
    for r in runs:
        tags = {**r.tags, MLFLOW_RUN_NAME: r.name}
        _validate_batch_log_data(
            [Metric(k, v, r.end_ms, s) for k, v, s in r.metrics],
            [Param(k, v) for k, v in r.params.items()],
            [RunTag(k, v) for k, v in tags.items()])
        run_rows.append(dict(
            run_uuid=r.run_id, name=r.name, artifact_uri=r.artifact_uri,
            experiment_id=int(r.experiment_id), source_type=SourceType.to_string(
                SourceType.UNKNOWN), source_name="", entry_point_name="",
            user_id=r.tags.get(MLFLOW_USER, "unknown"), status=r.status,
            start_time=r.start_ms, end_time=r.end_ms, deleted_time=None, source_version="",
            lifecycle_stage=LifecycleStage.ACTIVE))
        tag_rows += [dict(run_uuid=r.run_id, key=k, value=v) for k, v in tags.items()]
        param_rows += [dict(run_uuid=r.run_id, key=k, value=v) for k, v in r.params.items()]
        latest: dict[str, dict] = {}
        for key, value, step in r.metrics:
            is_nan, value = store.sanitize_metric_value(float(value))
            row = dict(run_uuid=r.run_id, key=key, value=value, timestamp=r.end_ms,
                       step=int(step), is_nan=is_nan)
            metric_rows.append(row)
            old = latest.get(key)  # the most recent by (step, timestamp, value), as MLflow
            if old is None or (row["step"], row["value"]) > (old["step"], old["value"]):
                latest[key] = row
        latest_rows += list(latest.values())
    with store.ManagedSessionMaker(read_only=False) as session:
        for model, rows in ((SqlRun, run_rows), (SqlTag, tag_rows), (SqlParam, param_rows),
                            (SqlMetric, metric_rows), (SqlLatestMetric, latest_rows)):
            if rows:
                session.execute(insert(model), rows)
