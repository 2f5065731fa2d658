"""The chapter beyond the thesis (vqe.pipelines.beyond) on a records frame with known answers,
and the peers' side of the benchmarks (benchmarks.episodic, benchmarks/peers/run.py)."""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vqe.pipelines import beyond

ROOT = Path(__file__).resolve().parents[1]


def frame(budget="full"):
    """beyond_mountaincar: lattice and tiles at n = 10, 2 trials of 8 episodes; each trial's
    return is -200 for episodes 0-5 and then its level (lattice -150 / -170, tiles -120 /
    -140); states grow to 100 (lattice) and 300 + trial (tiles)."""
    rows = []
    for store, levels, states in (("lattice", (-150.0, -170.0), (100, 100)),
                                  ("tiles", (-120.0, -140.0), (300, 301))):
        for trial in range(2):
            for ep in range(8):
                rows.append({"experiment": "beyond_mountaincar", "budget": budget,
                             "run_key": f"key-{store}", "trial": trial, "episode": ep,
                             "status": "ok", "message": "", "store_name": store,
                             "store_n": 10, "n_states": states[trial] if ep == 7 else 50,
                             "extra_episode_return": levels[trial] if ep >= 6 else -200.0})
    return pd.DataFrame(rows)


def test_tradeoff_table_is_the_final_quarter_and_the_last_states():
    table = beyond.tradeoff_table(frame())
    got = {(r.store_name, r.trial): (r.value, r.states) for r in table.itertuples()}
    assert got == {("lattice", 0): (-150.0, 100.0), ("lattice", 1): (-170.0, 100.0),
                   ("tiles", 0): (-120.0, 300.5), ("tiles", 1): (-140.0, 300.5)}


def test_report_section_rows():
    lines = beyond.section(frame())
    rows = [line for line in lines if line.startswith("| MountainCar")]
    assert rows[0].startswith("| MountainCar-v0 | full | Q-Table | 10 | -160.0 [")
    assert rows[0].endswith("| 100 | 2 |")
    assert rows[1].startswith("| MountainCar-v0 | full | tile coding | 10 | -130.0 [")
    assert rows[1].endswith("| 300 | 2 |")
    assert beyond.section(frame().iloc[0:0]) == []


def adaptive_frame():
    """frame() plus addition with LBG and with block counting (store_n null: not read), 2
    trials each: returns -100 / -110 (LBG) and -90 / -95 (blocks) over the last 2 episodes,
    states 196 at the end."""
    rows = []
    for grouping, levels in (("lbg", (-100.0, -110.0)), ("blocks", (-90.0, -95.0))):
        for trial in range(2):
            for ep in range(8):
                rows.append({"experiment": "beyond_mountaincar", "budget": "full",
                             "run_key": f"key-addition-{grouping}", "trial": trial,
                             "episode": ep, "status": "ok", "message": "",
                             "store_name": "addition", "store_n": np.nan,
                             "store_adapt_grouping": grouping,
                             "n_states": 196 if ep == 7 else 100,
                             "extra_episode_return": levels[trial] if ep >= 6 else -200.0})
    both = pd.concat([frame(), pd.DataFrame(rows)], ignore_index=True)
    return both.assign(store_adapt_grouping=both["store_adapt_grouping"].where(
        both["store_name"] == "addition", None))


def test_adaptive_stores_are_one_row_per_grouping():
    table = beyond.tradeoff_table(adaptive_frame())
    got = {(r.variant, r.trial): (r.value, r.states) for r in table.itertuples()}
    assert got[("addition (LBG)", 0)] == (-100.0, 196.0)
    assert got[("addition (block counting)", 1)] == (-95.0, 196.0)
    assert got[("Q-Table", 1)] == (-170.0, 100.0) and len(got) == 8
    rows = [line for line in beyond.section(adaptive_frame()) if line.startswith("| Mountain")]
    assert [r.split(" | ")[2:4] for r in rows] == [
        ["Q-Table", "10"], ["tile coding", "10"], ["addition (LBG)", "-"],
        ["addition (block counting)", "-"]]
    assert rows[2].startswith("| MountainCar-v0 | full | addition (LBG) | - | -105.0 [")


def test_full_is_read_before_quick():
    both = pd.concat([frame("quick").assign(extra_episode_return=0.0), frame("full")])
    sub, used = beyond.task_frame(both, "mountaincar")
    assert used == "full" and set(sub["budget"]) == {"full"}


@pytest.mark.parametrize("records", [frame, adaptive_frame])
def test_plot_writes_every_figure(tmp_path, records):
    figs = beyond.plot(records(), tmp_path, results=None)
    names = sorted(f.name for f in figs)
    assert names == sorted([f"{t}_{k}" for t in beyond.TASKS for k in ("curves", "tradeoff")]
                           + ["mountaincar_partitions"])
    assert all(f.png.is_file() and f.png.stat().st_size > 0 for f in figs)
    assert "budget full | 2 trials per point" in next(
        f.caption for f in figs if f.name == "mountaincar_tradeoff")


def test_peer_ratios_and_unavailable_peers(capsys, tmp_path):
    from benchmarks import episodic

    peers = {"peers": {"mushroom_qlearning": {"available": False, "reason": "no torch"},
                       "plain_gymnasium": {"available": True, "steps_per_s": 5000.0}}}
    assert episodic.peer_ratios(peers, 2.5e6) == {"plain_gymnasium": 500.0}
    assert "mushroom_qlearning unavailable (no torch): left out" in capsys.readouterr().out
    assert episodic.peer_figure(peers, Path("unused.png")) is None  # no curve: no figure
    assert episodic.read_peers(tmp_path / "peers.json") is None  # make peers not run


def test_peers_script_says_which_peer_it_cannot_import(tmp_path, monkeypatch):
    """In the project's venv mushroom-rl is not installed: the script records it as
    unavailable with the reason, and still measures the plain gymnasium learner."""
    pytest.importorskip("gymnasium")
    if "mushroom_rl" in sys.modules or _importable("mushroom_rl"):
        pytest.skip("mushroom-rl is installed here")
    out = tmp_path / "peers.json"
    monkeypatch.setattr(sys, "argv", ["run.py", "--out", str(out), "--steps", "300",
                                      "--repeats", "1", "--episodes", "2"])
    with pytest.raises(SystemExit) as code:
        runpy.run_path(str(ROOT / "benchmarks" / "peers" / "run.py"), run_name="__main__")
    assert code.value.code == 0
    assert "torch" not in sys.modules or hasattr(sys.modules["torch"], "Tensor")  # no stand-in
    data = json.loads(out.read_text())
    mushroom, plain = data["peers"]["mushroom_qlearning"], data["peers"]["plain_gymnasium"]
    assert mushroom["available"] is False and "mushroom_rl" in mushroom["reason"]
    assert plain["available"] is True and plain["steps_per_s"] > 0
    assert len(plain["curve"]["returns"]) == 2
    assert np.all(np.array(plain["curve"]["steps"]) == 200)  # MountainCar's time limit


def _importable(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None
