"""Every chapter figure and partition picture is written, non-empty, from quick-budget records."""

from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest
import synthetic

from pipelines import partition
from pipelines.__main__ import main, run

EXPECTED = MappingProxyType({
    "ch2": ("rewards_vs_dims", "time_vs_dims", "memory_vs_dims", "states_vs_dims"),
    "ch3": ("query_time", "build_time", "memory", "recall"),
    "ch4": ("fig4_9_rewards", "fig4_10_states", "fig4_11_rewards", "fig4_12_states",
            "radius_sweep"),
    "ch5": ("fig5_3_m1_noise", "fig5_10_m2_noise_sweep", "fig5_6_m1_rotation", "fig5_10_m2_noise",
            "fig5_13_heatmap_n10", "fig5_14_heatmap_n20", "fig5_13_14_offset",
            "fig5_15_rotation360", "fig5_1_lattice", "fig5_2_jittered", "fig5_4_lattice20",
            "fig5_5_rotated45", "fig5_8_lattice_m2", "fig5_9_jittered_m2"),
    "ch6": ("fig6_11_N7", "fig6_12_N6", "fig6_13_N4", "fig6_14_N3", "fig6_23_stationary",
            "fig6_24_moving", "fig6_5_first_stage", "fig6_8_addition_final",
            "fig6_17_addition_m1"),
    "ch7": ("fig7_4_rewards", "fig7_4_states", "fig7_2_integration", "fig7_5_before_after"),
    # beyond the thesis (no records here: panels that say "not run")
    "beyond": ("mountaincar_curves", "mountaincar_tradeoff", "cartpole_curves",
               "cartpole_tradeoff", "acrobot_curves", "acrobot_tradeoff", "pendulum_curves",
               "pendulum_tradeoff", "mountaincar_partitions"),
})
ALL = tuple((ch, name) for ch, names in EXPECTED.items() for name in names)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("quick")
    synthetic.write_all(root, trials=3, episodes=6, budget="quick", angle_step=45)
    return root


@pytest.fixture(scope="module")
def drawn(results):
    return run("all", results, quiet=True)


def test_the_run_draws_exactly_the_expected_figures(drawn):
    assert sorted((f.chapter, f.name) for f in drawn["figures"]) == sorted(ALL)


@pytest.mark.parametrize("chapter,name", ALL)
def test_figure_files_exist_and_name_their_source(results, drawn, chapter, name):
    for ext in ("png", "svg"):
        path = Path(results) / "figures" / chapter / f"{name}.{ext}"
        assert path.is_file() and path.stat().st_size > 5000, path
    fig = next(f for f in drawn["figures"] if (f.chapter, f.name) == (chapter, name))
    if chapter == "beyond":  # the synthetic records hold no beyond_* experiment
        assert "experiment beyond_" in fig.caption and "budget -" in fig.caption
        return
    assert "experiment ch" in fig.caption and "budget quick" in fig.caption
    assert "trial" in fig.caption


def test_report_is_written_at_the_quick_budget(results, drawn):
    md, page = drawn["report"]
    text = Path(md).read_text()
    assert Path(page).is_file()
    assert all(f"| C{i} |" in text for i in range(1, 11))
    assert all(c.budget == "quick" for c in drawn["claims"])


def test_cli_on_no_records_still_draws_and_reports_not_run(tmp_path, capsys):
    assert main(["ch4", "--results", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "report:" in out and "not run" in out
    assert (tmp_path / "figures" / "ch4" / "fig4_9_rewards.png").stat().st_size > 0
    assert main(["ch9", "--results", str(tmp_path)]) == 2


def test_partition_cli_draws_one_run(results, capsys, tmp_path):
    snaps = partition.find_snapshots(results)
    key = snaps["run_key"].iloc[0]
    out = tmp_path / "one.png"
    assert partition.main([key, "--results", str(results), "--out", str(out)]) == 0
    assert out.stat().st_size > 5000 and out.with_suffix(".svg").is_file()
    assert str(out) in capsys.readouterr().out
    assert partition.main(["nosuchrun", "--results", str(results)]) == 2
    assert partition.main([key, "--trial", "99", "--results", str(results)]) == 2


def test_raster_is_the_exact_nearest_site_with_lowest_index_ties():
    rng = np.random.default_rng(0)
    sites = rng.uniform(-100, 100, size=(50, 2))
    labels = partition.raster(sites, [-100, -100], [100, 100], resolution=64)
    centres = -100 + (np.arange(64) + 0.5) * 200 / 64
    px, py = np.meshgrid(centres, centres, indexing="xy")
    pts = np.column_stack([px.ravel(), py.ravel()])
    brute = np.argmin(((pts[:, None] - sites[None]) ** 2).sum(2), axis=1).reshape(64, 64)
    assert (labels == brute).all()
    twins = np.array([[0.0, 0.0], [0.0, 0.0], [10.0, 10.0]])  # duplicate sites: lowest wins
    assert set(np.unique(partition.raster(twins, [-1, -1], [11, 11], 16))) == {0, 2}


def test_greedy_and_changed_fraction():
    assert partition.greedy(np.array([[1.0, 1.0, 0.0], [0.0, 0.5, 2.0]])).tolist() == [0, 2]
    a = {"sites": np.array([[0.25, 0.5], [0.75, 0.5]]), "q": np.array([[1.0, 0], [0, 1.0]]),
         "obs_low": np.zeros(2), "obs_high": np.ones(2)}
    b = dict(a, q=np.array([[1.0, 0], [1.0, 0]]))
    assert partition.changed_fraction(a, a) == 0.0
    assert partition.changed_fraction(a, b) == pytest.approx(0.5)
    assert partition.action_labels("model1", 3) == ["straight", "right turn", "left turn"]
    assert partition.action_labels("model2", 4, 45)[1] == "action 1: 135 deg"
