"""``python -m vqe.records.ui [RESULTS_DIR]`` (``make ui``): MLflow's UI over a results dir.

Checks the store (vqe.records.mlflow_store: an outdated one is migrated aside, a broken one is
one line naming the rebuild command, exit status 3), prints a link to each experiment's runs
table, then becomes ``mlflow ui`` on 127.0.0.1 (only this machine; ``--host`` to change) with
the store ``RESULTS_DIR/mlflow.db`` and, as the destination it serves ``mlflow-artifacts:/``
URIs from, ``RESULTS_DIR/mlartifacts``: the runs' artifacts (config.yaml, the Parquet file,
learning_curve.png; the figures and report on the sweep runs) are found wherever the results
dir was copied to. MLflow 3.18's UI opens an experiment in its GenAI view, on an overview of
traces, whatever the experiment's ``mlflow.experimentKind`` tag says (the tracker sets it to
``custom_model_development``), hence the links straight to each runs table
(``#/experiments/<id>/runs?workflowType=machine_learning``).
Exit status 2 when RESULTS_DIR holds no store.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from vqe.records.locks import locked
from vqe.records.mlflow_store import StoreUnusable, ensure_store, rebuild_hint
from vqe.records.paths import RecordPaths

EXIT_USAGE, EXIT_ENVIRONMENT = 2, 3


def runs_url(base: str, experiment_id: str) -> str:
    """The UI's page of an experiment's runs table, in its "Model training" view (MLflow's
    default view is GenAI's, whose experiment page is an overview of traces)."""
    return f"{base}/#/experiments/{experiment_id}/runs?workflowType=machine_learning"


def runs_links(db: Path, base: str) -> list[tuple[str, str]]:
    """``(experiment name, URL of its runs table)`` for every active experiment holding runs."""
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{db}")
    out = []
    for exp in sorted(client.search_experiments(), key=lambda e: e.name):
        if client.search_runs([exp.experiment_id], max_results=1):
            out.append((exp.name, runs_url(base, exp.experiment_id)))
    return out


def command(paths: RecordPaths, host: str, port: int, workers: int = 2) -> list[str]:
    """The ``mlflow ui`` command line serving ``paths``' store and artifacts."""
    return [sys.executable, "-m", "mlflow", "ui", "--host", host, "--port", str(port),
            "--workers", str(workers),
            "--backend-store-uri", paths.default_tracking_uri(),
            "--artifacts-destination", str(paths.mlflow_artifacts)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vqe.records.ui",
                                 description="MLflow's UI over the store of a results dir.")
    ap.add_argument("results_dir", nargs="?", default="results",
                    help="the results dir (holds mlflow.db and mlartifacts/; default: results)")
    ap.add_argument("--host", default="127.0.0.1", help="address to listen on (127.0.0.1)")
    ap.add_argument("--port", type=int, default=5000, help="port (5000)")
    ap.add_argument("--workers", type=int, default=2,
                    help="server processes (2; MLflow's own default of 4 takes a minute to "
                         "start on a busy machine)")
    args = ap.parse_args(argv)
    paths = RecordPaths.of(args.results_dir)
    db = paths.mlflow_db
    if not db.is_file():
        print(f"ui: no MLflow store at {db}: run a sweep first, or `{rebuild_hint(paths.root)}`",
              file=sys.stderr)
        return EXIT_USAGE
    try:
        with locked(paths.mlflow_lock):
            repaired = ensure_store(db)
    except (StoreUnusable, OSError) as err:
        print(f"ui: {err}; rebuild it from the records with `{rebuild_hint(paths.root)}`",
              file=sys.stderr)
        return EXIT_ENVIRONMENT
    if repaired:
        print(f"ui: {repaired}")
    base = f"http://{args.host}:{args.port}"
    for name, url in runs_links(db, base):
        print(f"  {name:<24} {url}")
    print(f"ui: MLflow on {base} (Ctrl-C stops it)", flush=True)
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true",
           "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}  # no job-runner processes
    cmd = command(paths, args.host, args.port, args.workers)
    os.execve(cmd[0], cmd, env)  # the UI takes this process over (its pid, its signals)
    return 0  # not reached


if __name__ == "__main__":
    raise SystemExit(main())
