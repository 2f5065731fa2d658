"""Where a record came from: git commit, dirty flag, package versions (MLflow tags)."""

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
    """``git.commit``, ``git.dirty`` (tracked or untracked changes), ``version.<package>``."""
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain")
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
