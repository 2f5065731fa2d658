"""``make bench`` keeps what people wrote in results/bench.json (notes, history) and adds the
run it replaces to the history; a broken file stops it before any benchmark runs."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from benchmarks import run

ROOT = Path(__file__).resolve().parents[1]
OLD = {
    "cases": {"model2_lattice10": {"turns_per_s": 2.5e7, "target": 2.5e7, "runs": [2.5e7]},
              "model2_addition": {"turns_per_s": 9.0e6, "runs": [9.0e6]}},
    "date": "2026-12-14", "commit": "b05a664", "twin_ratio": 324.0,
    "adaptive_ratio": {"of_medians": {"model2_addition": 0.55}, "paired": {"model2_addition": 0.57},
                       "target": 0.5},
    "sweep": {"ratio": 1.14, "steal_fraction": 0.08}, "sweep_overhead": 1.14,
    "notes": ["read a case against the others of the same run"],
    "history": [{"commit": "5cde625", "turns_per_s": {"model2_lattice10": 2.76e7}}],
}
NEW = {"cases": {"model2_lattice10": {"turns_per_s": 2.6e7, "target": 2.5e7, "runs": [2.6e7]}},
       "date": "2026-12-18", "commit": "abc1234"}


def test_a_run_keeps_the_notes_and_appends_the_run_it_replaces():
    out = run.with_history(NEW, OLD)
    assert out["cases"] == NEW["cases"] and out["commit"] == "abc1234"
    assert out["notes"] == OLD["notes"]
    assert out["history"] == [
        {"commit": "5cde625", "turns_per_s": {"model2_lattice10": 2.76e7}},
        {"commit": "b05a664", "date": "2026-12-14",
         "turns_per_s": {"model2_lattice10": 2.5e7, "model2_addition": 9.0e6},
         "twin_ratio": 324.0, "adaptive_ratio": {"model2_addition": 0.57},
         "sweep_overhead": 1.14, "steal_fraction": 0.08},
    ]
    # a first run, or a file of notes only: nothing to summarise
    assert run.with_history(NEW, None) == {**NEW, "notes": [], "history": []}
    notes_only = {"notes": ["n"], "history": []}
    assert run.with_history(NEW, notes_only) == {**NEW, "notes": ["n"], "history": []}


def test_main_writes_the_run_with_the_kept_fields(tmp_path, monkeypatch):
    path = tmp_path / "bench.json"
    path.write_text(json.dumps(OLD))
    calls = []
    monkeypatch.setattr(run, "run_all", lambda repeats, only, results=None: calls.append(
        (repeats, only, results)) or dict(NEW))
    assert run.main(["--out", str(path), "--repeats", "2", "--only", "model2_lattice10"]) == 0
    assert calls == [(2, {"model2_lattice10"}, tmp_path)]
    written = json.loads(path.read_text())
    assert written == run.with_history(NEW, OLD)
    assert not path.with_suffix(".tmp").exists()


@pytest.mark.parametrize("text", ["{not json", "[1, 2]"])
def test_a_broken_bench_file_stops_before_any_benchmark(tmp_path, monkeypatch, capsys, text):
    path = tmp_path / "bench.json"
    path.write_text(text)
    monkeypatch.setattr(run, "run_all", lambda *a: pytest.fail("a benchmark ran"))
    assert run.main(["--out", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0]
    assert path.read_text() == text  # left as it was


def test_the_commit_names_the_checkout(tmp_path):
    assert run.commit(tmp_path) is None  # not a git checkout
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("the tests do not run in a git checkout")
    assert re.fullmatch(re.escape(head) + r"(\+dirty)?", run.commit(ROOT))


def test_the_committed_bench_file_has_notes_and_history():
    data = json.loads((ROOT / "results" / "bench.json").read_text())
    assert data["notes"] and all(isinstance(n, str) for n in data["notes"])
    assert data["history"] and all("commit" in h for h in data["history"])
    assert data["commit"]  # the run the README's speed table shows
