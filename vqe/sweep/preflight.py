"""Faults of the machine a sweep runs on, found before the first trial and told in one line.

An :class:`EnvironmentFault` says that the machine, the filesystem, the Dask scheduler or the
tracking server is not usable, and what to fix; ``python -m vqe`` prints it as one line and exits
with status 3 (vqe.app.EXIT_ENVIRONMENT), distinct from failed trials (1) and configuration
errors (2). Checked before anything runs: ``results_dir`` is a folder this process can write to
(created if missing; a small file is written, fsynced and removed) and an ``http(s)`` tracking
server answers within :data:`PROBE_SECONDS` (MLflow's own client, retries off). The same faults
met later (a disk filling up mid-sweep) are told by :func:`describe` in the same words.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
from collections.abc import Iterator
from pathlib import Path

from vqe.records import atomic

PROBE_SECONDS = 5  # how long the tracking server may take to answer the probe


class EnvironmentFault(OSError):
    """The machine, filesystem, scheduler or tracking server cannot be used (one-line message;
    an OSError, as the faults it stands for)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class UnusableEnvironment(BaseException):  # noqa: N818 - a wrapper, not an error of its own
    """An OSError (EnvironmentFault included) carried through Hydra to ``vqe.app.main``: Hydra
    turns an Exception from a callback into a warning and adds a line of its own to one from a
    task or launcher. BaseException, as vqe.app.InvalidConfig."""

    def __init__(self, err: OSError) -> None:
        super().__init__(str(err))
        self.err = err


_FIXES = {
    errno.ENOSPC: "no space left on the device: free some space",
    errno.EDQUOT: "disk quota exceeded: free some space or raise the quota",
    errno.EROFS: "the filesystem is read-only: use a writable folder",
    errno.EACCES: "permission denied: use a folder this user can write to",
    errno.EPERM: "operation not permitted: use a folder this user can write to",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EEXIST: "a part of the path is a file, not a folder",
    errno.EIO: "input/output error: the disk or network filesystem is failing",
}


def describe(err: OSError) -> str:
    """What an OSError of the filesystem means and what to do about it, with the file."""
    what = _FIXES.get(err.errno, err.strerror or str(err))
    return f"{what} ({err.filename})" if err.filename else what


def check_results_dir(root: str | os.PathLike, create: bool = True) -> None:
    """Raise EnvironmentFault unless ``root`` is (or can be made) a folder we can write to.

    ``create``: make it and write, fsync and remove a small file in it (the driver, once the
    configuration is known to be good); else write nothing and ask the OS about it or the
    nearest folder that exists above it (``vqe.app``, before Hydra makes its own folders)."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise EnvironmentFault(f"results_dir={root} is a file, not a folder: move the file "
                               "away or choose another results_dir")
    if not create:
        _check_writable_above(root)
        return
    probe = atomic.temp_path(root / ".write-probe")
    try:
        root.mkdir(parents=True, exist_ok=True)
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        try:
            os.write(fd, b"\0" * 4096)
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as err:
        raise EnvironmentFault(f"results_dir={root} cannot be written: {describe(err)}") from err
    finally:
        with contextlib.suppress(OSError):
            os.unlink(probe)


def _check_writable_above(root: Path) -> None:
    """``root``, or the nearest folder above it that exists, is a folder we may write in."""
    existing = root
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise EnvironmentFault(f"results_dir={root} cannot be made: {existing} is a file, not "
                               "a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        read_only = os.statvfs(existing).f_flag & os.ST_RDONLY
        what = _FIXES[errno.EROFS if read_only else errno.EACCES]
        raise EnvironmentFault(f"results_dir={root} cannot be written: {what} ({existing})")


@contextlib.contextmanager
def _env(**values: str) -> Iterator[None]:
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _reason(err: BaseException) -> str:
    """The gist of an MLflow/requests connection error (its messages run to several lines)."""
    text = " ".join(str(err).split())
    m = re.search(r"\[Errno -?\d+\] [^'\")]*", text)
    if m:
        return m.group(0).strip()
    if "timed out" in text.lower() or "timeout" in text.lower():
        return f"no answer within {PROBE_SECONDS} s"
    return text[:200]


def check_tracking_uri(uri: str) -> None:
    """Raise EnvironmentFault unless an ``http(s)`` tracking server at ``uri`` answers a search
    within PROBE_SECONDS (other URIs: checked when the store is opened, vqe.records.tracking)."""
    if not uri.startswith(("http://", "https://")):
        return
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    from mlflow.tracking import MlflowClient

    with _env(MLFLOW_HTTP_REQUEST_MAX_RETRIES="0", MLFLOW_HTTP_REQUEST_TIMEOUT=str(PROBE_SECONDS)):
        try:
            MlflowClient(tracking_uri=uri).search_experiments(max_results=1)
        except Exception as err:  # noqa: BLE001 - any failure: the server is not usable
            raise EnvironmentFault(
                f"mlflow_uri={uri}: the tracking server does not answer ({_reason(err)}): start "
                "it or correct mlflow_uri, or run with launcher.tracking=false; nothing was "
                "computed") from err
