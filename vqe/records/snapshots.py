"""Snapshot files: ``Snapshot.arrays()`` of one trial as an ``.npz`` that ``numpy.load`` reads.

Written byte-for-byte deterministically (fixed zip timestamps, sorted member order, no
compression), so the same trial gives the same file on any backend, and atomically.
"""

from __future__ import annotations

import io
import os
import zipfile

import numpy as np

from vqe.records import atomic
from vqe.result import Snapshot

_EPOCH = (1980, 1, 1, 0, 0, 0)  # the earliest zip timestamp: no wall clock in the file


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """The deterministic ``.npz`` encoding of ``arrays`` (members sorted by name)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[name]),
                                      allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_EPOCH)
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def write_snapshot(path: str | os.PathLike, snapshot: Snapshot) -> None:
    """Atomically write ``snapshot`` to ``path``."""
    atomic.write_bytes(path, npz_bytes(snapshot.arrays()))


def read_snapshot(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The arrays of a snapshot file (raises on a truncated or corrupt file)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def is_readable(path: str | os.PathLike) -> bool:
    """Cheap check that a snapshot exists and its zip directory is intact (not CRCs)."""
    try:
        with zipfile.ZipFile(path) as zf:
            return len(zf.namelist()) > 0
    except (OSError, zipfile.BadZipFile):
        return False
