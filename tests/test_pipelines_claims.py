"""Each chapter's score on synthetic tables with known answers, and the report built from them.

``synthetic.make_records(effect=True)`` builds every claimed pattern with a clear margin, so
every claim must come out reproduced; ``effect=False`` removes each pattern, so none may.
"""

import numpy as np
import pandas as pd
import pytest
import synthetic

from pipelines import claims, load, report, stats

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
    # counts recorded at episode ends miss a run that adds to 300 and merges within an episode
    # (the thesis records: peak 299, 131 merged per trial); the merge count decides
    merged = df.assign(extra_merged=0.0)
    merged.loc[rows & (merged["episode"] == 2), "extra_merged"] = 131.0
    c10 = next(c for c in report.evaluate(merged) if c.cid == "C10")
    assert not any("never started" in k.note for k in c10.checks)
    assert c10.verdict == claims.REPRODUCED
    none = next(c for c in report.evaluate(df.assign(extra_merged=0.0)) if c.cid == "C10")
    assert all("no episode of any trial merged" in k.note for k in none.checks)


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


def _shared_seeds(frame: pd.DataFrame) -> pd.DataFrame:
    """The records as a sweep writes them: trial k of every point seeded from (0, k)."""
    from vqe.seeding import trial_seed

    return frame.assign(sweep_seed=0, seed=[trial_seed(0, t) for t in frame["trial"]])


def test_shared_seeds_pair_every_declared_comparison(tmp_path):
    claim_list = report.evaluate(load.tidy(_shared_seeds(synthetic.make_records(effect=True))))
    checks = {(c.cid, k.name): k for c in claim_list for k in c.checks}
    assert all(c.verdict == claims.REPRODUCED for c in claim_list)
    paired = {key for key, k in checks.items() if k.pairing}
    shown = {key for key, k in checks.items() if k.other is not None and k.other.pairing}
    assert ("C3", "radius > lattice") in paired and ("C1", "equivalent") in paired
    assert ("C8", "N=3") in shown and ("C8", "N=3") not in paired  # shares no draw: not judged
    assert all(k.other is not None for key, k in checks.items() if key in paired)
    c7 = checks[("C7", "N=4, n=10: 45 > 0")]
    assert c7.n == 5 and c7.other.n > 5  # pooled offsets pair by their mean per trial
    text = report.markdown(claim_list, load.empty_frame(), "x")
    assert "| ↳ radius > lattice, unpaired | as above |" in text
    assert "## Paired and unpaired analyses" in text
    null = report.evaluate(load.tidy(_shared_seeds(synthetic.make_records(effect=False, seed=1))))
    assert all(c.verdict in (claims.NOT_REPRODUCED, claims.INCONCLUSIVE) for c in null)


def test_report_lists_the_checks_whose_verdict_the_pairing_changes():
    rng = np.random.default_rng(5)
    shared = rng.normal(0, 50, size=10)
    rows = [{"run_key": key, "trial": t, "value": 100 + shared[t] + up + rng.normal(0, 1),
             "sweep_seed": 0, "seed": t} for key, up in (("a", 3), ("b", 0)) for t in range(10)]
    table = pd.DataFrame(rows)
    a, b = (stats.select(table, run_key=k) for k in "ab")
    check = claims.directional("a > b", "records", a, b, 0.01, pairing=claims.SHARES_START)
    claim = claims.Claim("C3", "ch4", "a beats b", ("x",), [check], "thesis")
    assert report.pairing_changes([claim]) == [("C3", check)]
    text = report.markdown([claim], load.empty_frame(), "x")
    assert "| C3 | a > b | paired: " in text and "| reproduced | unpaired: " in text
    assert "inconclusive (not judged)" in text and "paired by (sweep seed, trial), 10 pairs" in text
    page = report.to_html([claim], load.empty_frame(), "x")
    assert "↳ a &gt; b, unpaired" in page and "Paired and unpaired analyses" in page
