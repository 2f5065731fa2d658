"""The adaptive benchmark's ratios (the figures themselves come from `make bench`)."""

import pytest

from benchmarks.adaptive import paired_ratios, ratios


def test_paired_ratios_take_each_rounds_own_ratio():
    # the machine halves its speed in round 2: the medians of the rates mix the two phases,
    # the paired ratio sees the same 0.5 in every round
    runs = {"model2_addition": [4.0, 2.0, 4.2], "model2_vqe14": [8.0, 4.0, 8.4],
            "model1_integration": [3.0, 1.0, 2.0], "model1_vqe13": [6.0, 4.0, 4.0]}
    paired = paired_ratios(runs)
    assert paired == {"model2_addition": pytest.approx(0.5),
                      "model1_integration": pytest.approx(0.5)}
    medians = {k: sorted(v)[1] for k, v in runs.items()}
    assert ratios(medians)["model1_integration"] == pytest.approx(2.0 / 4.0)
    assert ratios(medians)["model2_addition"] == pytest.approx(4.0 / 8.0)
    assert paired_ratios({"model2_addition": [1.0]}) == {}  # no reference, no ratio
