"""Records written before a column was declared stay valid: read completed, never rewritten
unless the driver writes the point anyway; ``migrate`` completes a dir on disk.

A file "from before" is made from a real sweep's file by dropping a parameter column the
point's trial reads (``store_n``), one it does not read (``nn_method``) and an extra
(``extra_merged``), which is what a file looks like once the schema has gained those columns.
"""

from __future__ import annotations

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tests.test_records_migrate import fail_if_called, tiny
from vqe.records.migrate import complete_files
from vqe.records.parquet import CorruptRecord, completed, read_point
from vqe.records.paths import RecordPaths
from vqe.records.schema import declared
from vqe.sweep.driver import plan, run_sweep
from vqe.sweep.points import Point

DROPPED = ["store_n", "nn_method", "extra_merged"]


def _write_older(file, table: pa.Table, dropped=DROPPED) -> None:
    """``file`` rewritten as a file of an older declared schema (its metadata kept)."""
    older = table.drop_columns(dropped).replace_schema_metadata(table.schema.metadata)
    pq.write_table(older, file, compression="zstd", write_page_checksum=True)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A results dir with one point of two trials; its file and its table as written."""
    root = tmp_path_factory.mktemp("complete")
    point = Point(tiny(5, trials=2, results_dir=root))
    run_sweep([point])
    file = RecordPaths.of(root).point("tiny", point.run_key)
    return root, point, file, pq.read_table(file)


@pytest.fixture
def older(recorded, tmp_path):
    """A copy of the recorded dir whose point file lacks the DROPPED columns."""
    import shutil

    root, point, file, table = recorded
    copy = tmp_path / "results"
    shutil.copytree(root, copy)
    cfg = tiny(5, trials=2, results_dir=copy)
    moved = Point(cfg)
    assert moved.run_key == point.run_key
    f = RecordPaths.of(copy).point("tiny", moved.run_key)
    _write_older(f, table)
    return copy, moved, f, table


def test_read_point_completes_an_older_file_with_the_points_values(older):
    _, point, f, table = older
    got = read_point(f, point.run_key, point.params)
    assert got.schema.equals(declared(), check_metadata=False)
    assert got.drop_columns(["seconds"]).equals(table.drop_columns(["seconds"]))
    assert got["store_n"].to_pylist() == [5] * got.num_rows  # read by the trial: its value
    assert got["nn_method"].null_count == got.num_rows  # not read: null, as written


def test_without_the_points_values_a_new_parameter_column_is_null(older):
    _, point, f, _ = older
    got = read_point(f, point.run_key)
    assert got["store_n"].null_count == got.num_rows


def test_a_sweep_over_an_older_file_runs_nothing_and_leaves_it_as_it_is(older):
    copy, point, f, _ = older
    before = f.read_bytes()
    assert plan([point]) == {point.run_key: []}
    summary = run_sweep([point], trial_fn=fail_if_called)
    assert summary.trials_run == 0 and not summary.corrupt
    assert f.read_bytes() == before


def test_a_sweep_asking_for_more_trials_writes_the_point_complete(older):
    copy, point, f, table = older
    more = Point(tiny(5, trials=3, results_dir=copy))
    assert more.run_key == point.run_key
    summary = run_sweep([more])
    assert summary.trials_run == 1 and not summary.corrupt
    new = pq.read_table(f)
    assert new.schema.equals(declared(), check_metadata=False)
    old_rows = new.filter(pa.compute.less(new["trial"], 2))
    assert old_rows.drop_columns(["seconds"]).equals(table.drop_columns(["seconds"]))


def test_migrate_completes_the_files_on_disk_once(older):
    copy, point, f, table = older
    assert complete_files(copy) == 1
    new = pq.read_table(f)
    assert new.schema.equals(declared(), check_metadata=False)
    assert new.equals(table.replace_schema_metadata(new.schema.metadata))
    assert complete_files(copy) == 0  # idempotent


def test_a_file_lacking_a_core_column_or_with_an_undeclared_one_is_still_corrupt(older):
    _, point, f, table = older
    _write_older(f, table, ["rewards"])
    with pytest.raises(CorruptRecord, match="rewards"):
        read_point(f, point.run_key, point.params)
    extra = table.append_column("surprise", pa.array([1] * table.num_rows))
    assert completed(extra, point.params) is extra
    reordered = table.drop_columns(["store_n"]).append_column(
        table.schema.field("store_n"), table["store_n"])
    assert completed(reordered.drop_columns(["nn_method"]), point.params).schema.names \
        != declared().names
