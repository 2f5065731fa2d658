"""Where a record came from: git commit, dirty flag, package versions (MLflow tags; the commit
and dirty flag are also columns of every record row, vqe.records.schema)."""

from __future__ import annotations

import functools
import platform
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = ("vqe", "numpy", "numba", "scipy", "hydra-core", "omegaconf", "pyarrow", "pandas",
            "joblib", "dask", "distributed", "mlflow")
REPO = Path(__file__).resolve().parents[2]


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True,
                             timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


@functools.lru_cache(maxsize=1)
def tags() -> dict[str, str]:
    """``git.commit``, ``git.dirty`` (tracked or untracked changes), ``version.<package>``.
    The commit is "unknown" unless the package's folder is a git checkout's top level (an
    installed package inside some other repository's tree does not take its commit)."""
    top = _git("rev-parse", "--show-toplevel")
    here = top is not None and Path(top).resolve() == REPO
    commit = _git("rev-parse", "HEAD") if here else None
    status = _git("status", "--porcelain") if here else None
    out = {
        "git.commit": commit or "unknown",
        "git.dirty": "unknown" if status is None else str(bool(status)).lower(),
        "version.python": platform.python_version(),
    }
    for name in PACKAGES:
        try:
            out[f"version.{name}"] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[f"version.{name}"] = "absent"
    return out


@functools.lru_cache(maxsize=1)
def short_tags() -> dict[str, str]:
    """``git.commit``, ``git.dirty`` and one ``versions`` tag ("numpy=2.4.6 numba=..."), for
    child runs (fewer rows per run than :func:`tags`, which the parent run carries)."""
    full = tags()
    versions = " ".join(f"{k[len('version.'):]}={v}" for k, v in full.items()
                        if k.startswith("version."))
    return {"git.commit": full["git.commit"], "git.dirty": full["git.dirty"],
            "versions": versions}


def git_state() -> dict[str, str | bool | None]:
    """The record columns ``git_commit`` and ``git_dirty`` of this checkout (None where git
    cannot tell: an installed package, no git), from :func:`tags`."""
    t = tags()
    commit = t["git.commit"] if t["git.commit"] != "unknown" else None
    dirty = {"true": True, "false": False}.get(t["git.dirty"])
    return {"git_commit": commit, "git_dirty": dirty}
