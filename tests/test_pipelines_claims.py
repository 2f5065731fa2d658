"""Each chapter's score on synthetic tables with known answers, and the report built from them.

``synthetic.make_records(effect=True)`` builds every claimed pattern with a clear margin, so
every claim must come out reproduced; ``effect=False`` removes each pattern, so none may.
"""

import pandas as pd
import pytest
import synthetic

from pipelines import claims, load, report

IDS = tuple(f"C{i}" for i in range(1, 11))


@pytest.fixture(scope="module")
def effect():
    return report.evaluate(load.tidy(synthetic.make_records(effect=True)))


@pytest.fixture(scope="module")
def null():
    return report.evaluate(load.tidy(synthetic.make_records(effect=False, seed=1)))


def test_every_claim_is_scored_once_in_order(effect):
    assert [c.cid for c in effect] == list(IDS)


@pytest.mark.parametrize("cid", IDS)
def test_known_effect_is_reproduced(effect, cid):
    claim = next(c for c in effect if c.cid == cid)
    failing = [(k.name, k.verdict, k.effect_text(), k.p_text()) for k in claim.checks
               if k.verdict != claims.REPRODUCED]
    assert claim.verdict == claims.REPRODUCED, failing
    assert claim.budget == "thesis" and claim.trials == 5


@pytest.mark.parametrize("cid", IDS)
def test_no_effect_is_never_reproduced(null, cid):
    claim = next(c for c in null if c.cid == cid)
    assert claim.verdict in (claims.NOT_REPRODUCED, claims.INCONCLUSIVE)


def test_missing_experiments_give_not_run():
    for claim in report.evaluate(load.empty_frame()):
        assert claim.verdict == claims.NOT_RUN
        assert all(k.verdict == claims.NOT_RUN for k in claim.checks)


def test_only_some_experiments_recorded():
    df = load.tidy(synthetic.make_records(experiments=["ch4_lattice"]))
    verdicts = {c.cid: c.verdict for c in report.evaluate(df)}
    assert verdicts["C2"] == claims.REPRODUCED
    assert all(v == claims.NOT_RUN for k, v in verdicts.items() if k != "C2")


def test_quick_budget_cannot_confirm_absolute_levels():
    df = load.tidy(synthetic.make_records(experiments=["ch4_lattice"], budget="quick"))
    c2 = next(c for c in report.evaluate(df) if c.cid == "C2")
    level = next(k for k in c2.checks if k.name == "about 1500")
    assert level.verdict == claims.INCONCLUSIVE and "thesis budget" in level.note
    assert c2.verdict == claims.INCONCLUSIVE and c2.budget == "quick"


def test_integration_that_never_started_is_inconclusive():
    df = load.tidy(synthetic.make_records(experiments=["ch7_integration"]))
    rows = df["store_name"] == "integration"
    df.loc[rows, "n_states"] = df.loc[rows, "n_states"].clip(upper=250)  # never reaches 300
    c10 = next(c for c in report.evaluate(df) if c.cid == "C10")
    assert c10.verdict == claims.INCONCLUSIVE
    assert all("never started" in k.note for k in c10.checks)


def test_integration_that_merged_within_an_episode_is_judged():
    """Episode-end state counts can stay below merge_min_added (300) while integration adds to
    300 and merges inside one episode (the shipped thesis records: peaks 178-299, 131 merges a
    trial): the merges recorded say it started, so C10's checks are computed."""
    df = load.tidy(synthetic.make_records(experiments=["ch7_integration"]))
    rows = df["store_name"] == "integration"
    df.loc[rows, "n_states"] = df.loc[rows, "n_states"].clip(upper=250)
    df["extra_merged"] = 0.0
    df.loc[rows & (df["episode"] == 1), "extra_merged"] = 131.0
    c10 = next(c for c in report.evaluate(df) if c.cid == "C10")
    assert not any("never started" in k.note for k in c10.checks)
    assert all(k.effect_text() != "-" for k in c10.checks)
    df["extra_merged"] = 0.0  # no merge anywhere: never started
    c10 = next(c for c in report.evaluate(df) if c.cid == "C10")
    assert all("never started" in k.note for k in c10.checks)


def test_report_lists_each_claim_with_its_computed_verdict(effect, null, tmp_path):
    df = load.tidy(synthetic.make_records(effect=False, seed=1, experiments=["ch4_lattice"]))
    md, page = report.write(null, df, tmp_path)
    text = md.read_text()
    rows = [line for line in text.splitlines() if line.startswith("| C")]
    assert [r.split("|")[1].strip() for r in rows] == list(IDS)
    for row, claim in zip(rows, null, strict=True):
        assert f"**{claim.verdict}**" in row
    assert "<table>" in page.read_text() and "C10" in page.read_text()
    table = report.table(effect)
    assert isinstance(table, pd.DataFrame) and list(table["claim"]) == list(IDS)
