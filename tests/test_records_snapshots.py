"""Snapshot checksums (issue 14 item 5): a snapshot with a flipped byte does not count as
recorded; its trial is recomputed, the damaged file kept aside, and the new file has the bytes
the uninterrupted sweep wrote."""

from __future__ import annotations

import io
import zipfile

import numpy as np
from test_sweep_faults import grid, snapshots, tiny

from vqe.records.paths import RecordPaths
from vqe.records.snapshots import is_readable, npz_bytes, npz_problem, snapshot_problem
from vqe.sweep import Point, run_sweep
from vqe.trial import run_trial


def data_offset(npz: bytes, member: str) -> int:
    """Where the array data of ``member`` (e.g. ``q.npy``) starts in an uncompressed npz."""
    info = zipfile.ZipFile(io.BytesIO(npz)).getinfo(member)
    npy = npz.index(b"\x93NUMPY", info.header_offset)
    return npy + 10 + int.from_bytes(npz[npy + 8:npy + 10], "little")  # npy format 1.0


def test_every_flipped_byte_and_truncation_of_a_snapshot_is_caught(tmp_path):
    snap = run_trial(tiny(tmp_path, store__n=3), 0).snapshot
    data = npz_bytes(snap.arrays())
    path = tmp_path / "s.npz"
    path.write_bytes(data)
    assert snapshot_problem(path) == "" and is_readable(path)
    assert sorted(np.load(path).files) == sorted(snap.arrays())  # numpy ignores the comment
    for i in range(len(data)):
        assert npz_problem(data[:i] + bytes([data[i] ^ 0x10]) + data[i + 1:]), \
            f"flip at byte {i} of {len(data)} not caught"
    for n in range(len(data)):
        assert npz_problem(data[:n]), f"truncation to {n} bytes not caught"
    path.write_bytes(data[:-1])
    assert not is_readable(path) and snapshot_problem(tmp_path / "none.npz") == "missing"


def test_a_snapshot_written_before_checksums_is_checked_by_its_member_crcs():
    data = npz_bytes({"q": np.arange(12.0)})
    legacy = data[:-20] + b"\0\0"  # the same archive without the comment, as written before
    assert npz_problem(legacy) == ""
    start = data_offset(legacy, "q.npy")
    assert "CRC" in npz_problem(legacy[:start + 3] + b"\xff" + legacy[start + 4:])


def test_a_flipped_snapshot_byte_reruns_its_trial_with_the_same_bytes(tmp_path):
    pts = grid(tmp_path, ns=(4,), trials=3)
    run_sweep(pts)
    before = snapshots(tmp_path)
    paths = RecordPaths.of(tmp_path)
    file = paths.snapshot("tiny", pts[0].run_key, 1)
    raw = bytearray(file.read_bytes())
    raw[data_offset(bytes(raw), "q.npy") + 5] ^= 0x01  # a Q value
    file.write_bytes(bytes(raw))
    summary = run_sweep(pts)
    assert summary.trials_run == 1 and summary.ok == 1
    assert len(summary.corrupt) == 1 and "checksum mismatch" in summary.corrupt[0]
    assert any("recomputed corrupt record" in line and "trial-1.npz" in line
               for line in summary.lines())
    assert snapshots(tmp_path) == before
    (moved,) = paths.corrupt("tiny").iterdir()
    assert moved.name == f"{pts[0].run_key}.trial-1.0.npz" and moved.read_bytes() == raw
    assert run_sweep(pts).trials_run == 0


def test_unrelated_points_are_not_touched_by_a_bad_snapshot(tmp_path):
    pts = [Point(tiny(tmp_path, trials=1, store__n=n), (f"store.n={n}",)) for n in (4, 5)]
    run_sweep(pts)
    paths = RecordPaths.of(tmp_path)
    paths.snapshot("tiny", pts[0].run_key, 0).write_bytes(b"not a zip")
    summary = run_sweep(pts)
    assert summary.trials_run == 1 and summary.points_before == 1
