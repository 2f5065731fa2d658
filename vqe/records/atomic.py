"""Atomic file replacement: write a hidden temporary file in the target's folder (or another
folder of the same filesystem), fsync, rename.

A reader (or a process started after a SIGKILL) sees either the old file or the complete new one,
never a partial file under the final name. Temporary names carry the writer's pid, so leftovers of
dead writers can be told from a live writer's file and removed (:func:`remove_stale_temps`).
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
from collections.abc import Iterator
from pathlib import Path

_TEMP = re.compile(r"^\..+\.tmp-(\d+)-[0-9a-f]+$")


def temp_path(path: Path, folder: Path | None = None) -> Path:
    """A fresh hidden temporary name for ``path`` in ``folder`` (default: next to it; it must be
    on the same filesystem, so the rename is atomic)."""
    name = f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
    return (path.parent if folder is None else Path(folder)) / name


@contextlib.contextmanager
def replacing(path: str | os.PathLike, temp_dir: str | os.PathLike | None = None
              ) -> Iterator[Path]:
    """Yield a temporary path to write (in ``temp_dir``, default the target's folder); on
    success fsync it and rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if temp_dir is not None:
        Path(temp_dir).mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path, temp_dir)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Atomically replace ``path`` with ``data``."""
    with replacing(path) as tmp:
        tmp.write_bytes(data)


def pid_alive(pid: int) -> bool:
    """True if a process with this id exists (on this machine)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temps(folder: str | os.PathLike) -> int:
    """Delete temporary files in ``folder`` whose writer process is gone; return how many."""
    removed = 0
    with contextlib.suppress(FileNotFoundError):
        for entry in os.scandir(folder):
            m = _TEMP.match(entry.name)
            if m and not pid_alive(int(m.group(1))):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
                    removed += 1
    return removed
