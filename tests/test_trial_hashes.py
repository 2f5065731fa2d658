"""The kernel's trials are the bytes they were before the world interface (issue 15 item 1).

tests/trial_hashes.json holds the hash of every trial record of tests/trial_hashes.py's
configurations (every world x store kind x policy, the world switches, other action counts
and bait counts, VQE arrangements, growing stores, other learner settings), computed on the
positional turn loop before the worlds became plug-ins. A refactor of the loop, the worlds or
the stores must give the same hashes.
"""

from __future__ import annotations

import json

import pytest
import trial_hashes


@pytest.mark.slow
def test_every_hashed_trial_gives_its_recorded_bytes():
    want = json.loads(trial_hashes.HASH_FILE.read_text())
    cases = dict(trial_hashes.cases())
    assert {key.rsplit("/", 1)[0] for key in want} == set(cases)
    assert len(want) == len(cases) * len(trial_hashes.TRIALS)
    wrong = [key for key in sorted(want)
             if trial_hashes.trial_hash(cases[key.rsplit("/", 1)[0]], int(key.rsplit("/", 1)[1]))
             != want[key]]
    assert not wrong, f"{len(wrong)} of {len(want)} trials changed: {wrong[:10]}"
