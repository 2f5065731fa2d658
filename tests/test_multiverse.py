"""The multiverse of readings (issue 17, item 2): readings, their override lines, and a
2-reading multiverse run end to end whose robustness table must equal the verdicts computed
directly from each reading's records (vqe/multiverse.py, vqe/pipelines/robustness.py)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd
import pytest
from test_configs import sweep_points

from vqe import multiverse as mv
from vqe.pipelines import claims, report, robustness
from vqe.pipelines.load import load_records


def test_readings_are_stable_distinct_and_cover_every_alternative():
    first, again = mv.readings(), mv.readings()
    assert [r.id for r in first] == [r.id for r in again]
    assert [r.values for r in first] == [r.values for r in again]  # the joint sample is seeded
    ids = [r.id for r in first]
    assert len(ids) == len(set(ids))
    ones = {(cid, v) for r in first if r.kind == "one" for cid, v in r.values.items()}
    assert ones == {(c.id, v) for c in mv.CHOICES for v in c.options}
    assert all(len(r.values) == 1 for r in first if r.kind == "one")
    joint = [r for r in first if r.kind == "joint"]
    assert len(joint) == mv.N_JOINT and all(len(r.values) > 1 for r in joint)
    assert {r.kind for r in first} == {"pinned", "one", "joint", "calibrated"}
    for c in mv.CHOICES:
        assert c.pinned not in c.options, c.id


def test_a_choice_only_reaches_the_experiments_that_read_it():
    by_id = {r.id: r for r in mv.readings()}
    assert mv.overrides(by_id["blocks_20"], "ch6_m2_addition") == ["store.adapt.blocks=20"]
    assert mv.overrides(by_id["blocks_20"], "ch6_m1_addition") == []  # LBG in Model I
    assert not mv.moves(by_id["blocks_20"], "ch4_lattice")
    assert mv.overrides(by_id["disc_3"], "ch5_m2_noise") == ["env.reward_radius=3"]
    assert mv.overrides(by_id["bait_3"], "ch5_m2_noise") == []
    assert mv.overrides(by_id["bait_3"], "ch4_lattice") == ["env.bait_half=3"]
    assert mv.overrides(by_id["step_8"], "ch7_integration") == ["env.step_min=3.2",
                                                                "env.step_max=8"]
    softmax = mv.Reading("x", "joint", {"policy": "softmax", "epsilon": 0.1})
    assert mv.overrides(softmax, "ch4_lattice") == ["learner.policy=softmax"]  # epsilon unread
    # the episode factor keeps the turns per trial
    lines = mv.budget_lines(mv.BUDGETS["reduced"], "ch4_lattice", by_id["episodes_2"])
    e, t = mv.BUDGETS["reduced"].sizes["ch4_lattice"]
    assert f"budget.episodes={2 * e}" in lines and f"budget.turns={t // 2}" in lines


ROOT = Path(__file__).resolve().parents[1]


def test_the_calibrated_reading_is_the_shipped_search_s_choice():
    """CALIBRATED is the search's nearest level to the target (results/multiverse/
    calibration.json, written by python -m vqe.multiverse calibrate), a bait size only."""
    data = json.loads((ROOT / "results" / "multiverse" / "calibration.json").read_text())
    levels = {row["bait_half"]: row["level"] for row in data["search"]}
    nearest = min(levels, key=lambda b: abs(levels[b] - data["target"]))
    assert data["chosen"] == {"bait": nearest} == mv.CALIBRATED
    cal = next(r for r in mv.readings() if r.kind == "calibrated")
    assert mv.overrides(cal, "ch4_lattice") == [f"env.bait_half={nearest:g}"]
    assert mv.overrides(cal, "ch5_m2_noise") == []  # Model II's disc is the thesis's


def test_the_shipped_records_are_refused_as_a_root():
    with pytest.raises(SystemExit):
        mv.plan(root="results/thesis")


@pytest.mark.slow
@pytest.mark.parametrize("experiment", list(mv.EXPERIMENTS))
def test_every_reading_composes_for_every_experiment(experiment):
    """Each experiment composes and validates (unknown or unread keys refused: exit 2) under
    every choice at once, at its first and at its last alternative (a reading moving every
    key the experiment reads), with the multiverse's grid and budget lines; the metadata in
    mv.EXPERIMENTS is the composed configuration's."""
    for pick in (0, -1):
        values = {c.id: c.options[pick] for c in mv.CHOICES}
        if pick == -1:
            values.pop("policy")  # keep e-greedy so that epsilon is read
        r = mv.Reading("all", "joint", values)
        argv = [*mv.budget_lines(mv.BUDGETS["reduced"], experiment, r),
                *mv.GRIDS[experiment], *mv.overrides(r, experiment)]
        points = sweep_points(f"+experiment={experiment}", *argv)
        meta = mv.EXPERIMENTS[experiment]
        assert {p.cfg.env.name for p in points} == {meta.world}
        assert {p.cfg.store.name for p in points} == set(meta.stores)
        assert {p.cfg.env.random_step for p in points} == {meta.random_step}
        assert {p.cfg.budget.name for p in points} == {"custom"}


def test_the_summary_counts_only_the_readings_that_rerun_a_claim():
    """A hand-made verdict table: counts over ran rows, flips are one-at-a-time readings whose
    verdict differs from pinned's, an inherited calibrated verdict is marked."""
    R, N, inc = claims.REPRODUCED, claims.NOT_REPRODUCED, claims.INCONCLUSIVE
    rows = [("pinned", "pinned", "pinned", "C4", R, True),
            ("step_3", "one", "step=3", "C4", N, True),
            ("step_8", "one", "step=8", "C4", R, True),
            ("blocks_20", "one", "blocks=20", "C4", R, False),
            ("joint_01", "joint", "step=3, q_init=0", "C4", inc, True),
            ("calibrated", "calibrated", "calibrated: bait=1.5", "C4", R, False)]
    table = pd.DataFrame([dict(zip(["reading", "kind", "label", "claim", "verdict", "ran"], r,
                                   strict=True)) for r in rows]).assign(checks="")
    s = robustness.summary(table).iloc[0]
    assert (s["readings"], s["reproduced"], s["not reproduced"], s["inconclusive"]) == (4, 2, 1, 1)
    assert s["flipped by (one at a time)"] == "step=3 -> not reproduced"
    assert s["calibrated"] == "reproduced (not rerun: = pinned)"
    letters = robustness.matrix(table)["C4"].tolist()
    assert letters == ["R", "N", "R", "r", "I", "r"]


TINY = mv.Budget("tiny", "quick", {"ch5_m2_noise": (4, 1500)}, 3)


@pytest.mark.slow
def test_a_two_reading_multiverse_end_to_end(tmp_path, monkeypatch):
    """pinned + alpha_0.3 on C6 at a tiny budget, through the ordinary sweep driver; a third
    reading (blocks_20) moves nothing C6 reads, so it runs nothing and inherits pinned's
    verdict. The robustness table equals report.evaluate on each reading's own records."""
    monkeypatch.setitem(mv.BUDGETS, "tiny", TINY)
    monkeypatch.setattr(sys, "argv", ["vqe"])
    monkeypatch.chdir(tmp_path)
    by_id = {r.id: r for r in mv.readings()}
    chosen = [by_id["pinned"], by_id["alpha_0.3"], by_id["blocks_20"]]
    root = tmp_path / "mv"
    out = mv.run("tiny", root, claims=["C6"], tracking=False, reading_list=chosen, quiet=True,
                 extra=("launcher.backend=serial", "launcher.progress=false"))
    assert out["failed"] == [] and out["sweeps"] == 2
    assert not (root / "tiny" / "blocks_20").exists()
    direct = {}
    for r in chosen[:2]:
        df = load_records(root / "tiny" / r.id)
        assert set(df["experiment"]) == {"ch5_m2_noise"}
        assert set(df["budget"]) == {"custom"} and df["trial"].nunique() == 3
        direct[r.id] = next(c for c in report.evaluate(df) if c.cid == "C6")
    # the two readings differ in what they computed
    assert not load_records(root / "tiny" / "pinned")["rewards"].equals(
        load_records(root / "tiny" / "alpha_0.3")["rewards"])
    paths = robustness.write(root, "tiny", chosen, ["C6"])
    table = pd.read_csv(paths["csv"], keep_default_na=False)
    got = dict(zip(table["reading"], table["verdict"], strict=True))
    assert got == {"pinned": direct["pinned"].verdict, "alpha_0.3": direct["alpha_0.3"].verdict,
                   "blocks_20": direct["pinned"].verdict}
    assert list(table["ran"].astype(str)) == ["True", "True", "False"]
    checks = dict(zip(table["reading"], table["checks"], strict=True))
    assert checks["alpha_0.3"] == "; ".join(f"{k.name}: {k.verdict}"
                                            for k in direct["alpha_0.3"].checks)
    s = robustness.summary(robustness._stored(root)[0][1]).iloc[0]
    verdicts = [direct["pinned"].verdict, direct["alpha_0.3"].verdict]
    assert s["readings"] == 2 and s["pinned"] == verdicts[0]
    for v in claims.VERDICTS:
        assert s[v] == verdicts.count(v)
    flipped = verdicts[1] != verdicts[0]
    assert (s["flipped by (one at a time)"] == "none") == (not flipped)
    assert paths["png"].is_file() and (root / "tiny" / "robustness_tiny.svg").is_file()
    md = "\n".join(robustness.section_md(root, tmp_path))
    assert "Robustness across readings" in md and "| C6 |" in md
    assert robustness.section_md(tmp_path / "nothing") == []
    # the claims report carries the section (python -m pipelines report --multiverse ROOT)
    from vqe.pipelines.__main__ import run as pipelines_run

    made = pipelines_run("report", tmp_path / "results", multiverse=root, quiet=True)
    page_md, page_html = (p.read_text() for p in made["report"])
    assert "## Robustness across readings" in page_md and "robustness_tiny.png" in page_md
    assert "<h2>Robustness across readings" in page_html
