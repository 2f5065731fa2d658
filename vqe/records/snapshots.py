"""Snapshot files: ``Snapshot.arrays()`` of one trial as an ``.npz`` that ``numpy.load`` reads.

Written byte-for-byte deterministically (fixed zip timestamps, sorted member order, no
compression), so the same trial gives the same file on any backend, and atomically.

Each file carries a checksum of itself: the zip archive comment (the file's last 18 bytes,
which ``numpy.load`` ignores) is ``vqe-crc32=<8 hex digits>``, the CRC-32 of every byte before
it. The resume check (:func:`is_readable`) reads the whole file and verifies it, so a flipped
byte anywhere (data, headers, directory, the comment itself) or a truncation makes the trial
recomputed. CRC-32, as Parquet's page checksums: it catches every error burst up to 32 bits and
any other corruption but one in 2^32, and reading plus checking costs about what opening the zip
directory did (docs/interpretations.md, "Snapshot checksums"). Files written before the
checksum (no such comment) are checked by the CRC-32 of each zip member instead.
"""

from __future__ import annotations

import io
import os
import zipfile
import zlib

import numpy as np

from vqe.records import atomic
from vqe.result import Snapshot

_EPOCH = (1980, 1, 1, 0, 0, 0)  # the earliest zip timestamp: no wall clock in the file
_TAG = b"vqe-crc32="  # the archive comment: _TAG + 8 hex digits
_COMMENT = len(_TAG) + 8
_EOCD = b"PK\x05\x06"  # signature of the zip's end record (22 bytes + the comment)


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """The deterministic ``.npz`` encoding of ``arrays`` (members sorted by name), ending in
    its checksum comment."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        zf.comment = _TAG + b"0" * 8  # the length is fixed: the bytes before it are final
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[name]),
                                      allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_EPOCH)
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue())
    body = buf.getvalue()[:-_COMMENT]
    return body + _TAG + b"%08x" % zlib.crc32(body)


def write_snapshot(path: str | os.PathLike, snapshot: Snapshot) -> None:
    """Atomically write ``snapshot`` to ``path``."""
    atomic.write_bytes(path, npz_bytes(snapshot.arrays()))


def read_snapshot(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The arrays of a snapshot file (raises on a truncated or corrupt file)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def snapshot_problem(path: str | os.PathLike) -> str:
    """What is wrong with a snapshot file: "" if it is intact, "missing", or the fault found
    (reads the whole file; see the module docstring)."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        return "missing"
    except OSError as err:
        return f"unreadable ({err.strerror or err})"
    return npz_problem(data)


def npz_problem(data: bytes) -> str:
    """What is wrong with the bytes of a snapshot file ("" if nothing)."""
    if data[-22:-18] == _EOCD and data[-2:] == b"\0\0":  # no archive comment: an older file
        return _legacy_problem(data)
    body, comment = data[:-_COMMENT], data[-_COMMENT:]
    try:
        stored = int(comment[len(_TAG):], 16) if comment.startswith(_TAG) else None
    except ValueError:
        stored = None
    if stored is None:
        return "checksum comment missing or damaged"
    return "" if zlib.crc32(body) == stored else "checksum mismatch (the file has changed)"


def _legacy_problem(data: bytes) -> str:
    """A snapshot without the checksum comment: every zip member's CRC-32 is verified (the
    array data, not every header byte)."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            if not zf.namelist():
                return "no arrays"
            bad = zf.testzip()
    except (OSError, zipfile.BadZipFile, EOFError, ValueError, KeyError, RuntimeError,
            NotImplementedError) as err:  # what zipfile raises for damaged headers
        return f"not a readable zip ({err})"
    return f"member {bad} fails its CRC-32" if bad else ""


def is_readable(path: str | os.PathLike) -> bool:
    """True if the snapshot exists and its checksum holds (reads the whole file)."""
    return not snapshot_problem(path)
