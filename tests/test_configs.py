"""Every experiment config composes, validates, and expands into the sweep docs/model.md §8 pins
(thesis budget), a coarser one at budget=quick, and narrows / extends as Hydra users expect."""

from __future__ import annotations

import contextlib
from collections import Counter
from pathlib import Path
from types import MappingProxyType

import pytest

from vqe.app import CONF_DIR, experiment_overrides, register
from vqe.sweep.compose import compose_points
from vqe.sweep.hydra_launch import job_overrides
from vqe.sweep.points import dedupe

EXPERIMENTS = tuple(sorted(p.stem for p in Path(CONF_DIR, "experiment").glob("*.yaml")))

# id: (episodes, turns, trials at the thesis budget, thesis points, quick points)
MINE = MappingProxyType({
    "ch4_lattice": (400, 100_000, 10, 2, 2),
    "ch4_radius": (400, 100_000, 10, 12, 4),
    "ch5_m1_noise": (20, 100_000, 10, 12, 12),
    "ch5_m1_rotation": (20, 100_000, 10, 19, 7),
    "ch5_m2_noise": (20, 100_000, 10, 12, 12),
    "ch5_m2_rotation": (20, 100_000, 10, 2 * 19 * 19 * 3, 42),
    "ch5_m2_rotation360": (20, 100_000, 10, 2 * 73, 25),
})


@contextlib.contextmanager
def hydra_compose(overrides):
    """The composed primary config (with its hydra node) and Hydra's config loader."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    register()
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("config", overrides=experiment_overrides(list(overrides)),
                      return_hydra_config=True)
        yield cfg, GlobalHydra.instance().config_loader()


def sweep_points(*arguments):
    """The points ``python -m vqe -m ARGUMENTS`` would run (composed and validated)."""
    arguments = experiment_overrides(list(arguments))
    plain = [a for a in arguments if "," not in a and "range(" not in a]
    with hydra_compose(plain) as (cfg, loader):
        jobs = job_overrides(loader, dict(cfg.hydra.sweeper.params or {}), arguments)
        return compose_points(loader, cfg, jobs, cfg.hydra.launcher.get("trial_fn"))


# beyond the thesis (vqe.pipelines.beyond): budgets full and quick, no thesis budget
BEYOND = tuple(name for name in EXPERIMENTS if name.startswith("beyond_"))


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_composes_at_both_budgets(name):
    main = "full" if name in BEYOND else "thesis"
    thesis = sweep_points(f"+experiment={name}", f"budget={main}")
    quick = sweep_points(f"+experiment={name}", "budget=quick")
    for points, budget in ((thesis, main), (quick, "quick")):
        assert points, name
        assert {p.cfg.experiment for p in points} == {name}  # the id is the file name
        assert {p.cfg.budget.name for p in points} == {budget}
        if name in BEYOND:
            # a fixed store does not read store.adapt.grouping, an adaptive one store.n: the
            # grid repeats their points and the driver runs each once (dedupe)
            kinds = Counter(p.cfg.store.name for p in dedupe(points))
            sizes = len({p.cfg.store.n for p in points})
            assert kinds == {"lattice": sizes, "vqe": sizes, "tiles": sizes,
                             "addition": 2, "integration": 2}, kinds
        else:
            assert len({p.run_key for p in points}) == len(points)
    t, q = thesis[0].cfg, quick[0].cfg
    assert q.budget.turns * q.budget.episodes <= t.budget.turns * t.budget.episodes
    assert q.trials <= t.trials and len(quick) <= len(thesis)


@pytest.mark.parametrize("name", sorted(MINE))
def test_thesis_and_quick_grids(name):
    episodes, turns, trials, n_thesis, n_quick = MINE[name]
    thesis = sweep_points(f"+experiment={name}")
    assert len(thesis) == n_thesis
    assert {(p.cfg.budget.episodes, p.cfg.budget.turns, p.cfg.trials) for p in thesis} == {
        (episodes, turns, trials)}
    quick = sweep_points(f"+experiment={name}", "budget=quick")
    assert len(quick) == n_quick
    assert {p.cfg.trials for p in quick} == {3}


@pytest.mark.parametrize("name", BEYOND)
def test_beyond_experiments_refuse_the_thesis_budget(name):
    from vqe.config import ConfigError

    with pytest.raises(ConfigError) as err:
        sweep_points(f"+experiment={name}")
    assert str(err.value) == (f"budget=thesis: {name} has no thesis budget (it is not the "
                              "thesis's): use budget=full or budget=quick")
    full = sweep_points(f"+experiment={name}", "budget=full")
    assert {p.cfg.store.name for p in full} == {"lattice", "vqe", "tiles", "addition",
                                                "integration"}
    assert {p.cfg.store.adapt.first_scope for p in full
            if p.cfg.store.name in ("addition", "integration")} == {"path"}
    assert {(p.cfg.learner.alpha, p.cfg.learner.gamma, p.cfg.learner.epsilon,
             p.cfg.learner.q_init) for p in full} == {(0.1, 0.99, 0.1, 0.0)}
    assert {p.cfg.trials for p in full} == {10}


def axis(points, get):
    return sorted({get(p.cfg) for p in points})


def test_ch5_m2_rotation_is_the_thesis_grid():
    pts = sweep_points("+experiment=ch5_m2_rotation")
    angles = [float(a) for a in range(0, 95, 5)]
    assert axis(pts, lambda c: c.store.angle) == angles
    assert axis(pts, lambda c: c.env.action_angle) == angles
    assert axis(pts, lambda c: c.env.n_actions) == [3, 4, 6]
    assert axis(pts, lambda c: c.store.n) == [10, 20]
    assert axis(pts, lambda c: (c.env.name, c.store.name)) == [("model2", "vqe")]
    assert set(pts[0].swept) == {"env.action_angle", "env.n_actions", "store.angle", "store.n"}


def test_other_grids_hold_the_spec_values():
    radius = sweep_points("+experiment=ch4_radius")
    assert axis(radius, lambda c: c.store.radius) == [
        0.03, 0.04, 0.044, 0.045, 0.05, 0.053, 0.06, 0.07, 0.075, 0.08, 0.085, 0.09]
    assert axis(radius, lambda c: (c.env.name, c.env.n_baits, c.store.name)) == [
        ("baitworld", 2, "radius")]
    noise = sweep_points("+experiment=ch5_m1_noise")
    assert axis(noise, lambda c: c.store.noise) == [0.0, 0.01, 0.02, 0.03, 0.04, 0.05]
    assert axis(noise, lambda c: c.env.name) == ["model1"]
    m2noise = sweep_points("+experiment=ch5_m2_noise")
    assert axis(m2noise, lambda c: c.store.noise) == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    rot = sweep_points("+experiment=ch5_m1_rotation")
    assert axis(rot, lambda c: c.store.n) == [20]
    full = sweep_points("+experiment=ch5_m2_rotation360")
    assert axis(full, lambda c: c.store.angle) == [float(a) for a in range(0, 365, 5)]
    assert axis(full, lambda c: (c.env.n_actions, c.env.action_angle)) == [(4, 45.0)]
    lattice = sweep_points("+experiment=ch4_lattice")
    assert axis(lattice, lambda c: c.store.n) == [10, 15]
    assert axis(lattice, lambda c: (c.env.name, c.env.n_baits, c.store.name)) == [
        ("baitworld", 2, "lattice")]


def test_command_line_narrows_and_extends_the_sweep():
    narrowed = sweep_points("+experiment=ch5_m2_rotation", "store.n=10", "env.n_actions=4")
    assert len(narrowed) == 19 * 19
    assert axis(narrowed, lambda c: (c.store.n, c.env.n_actions)) == [(10, 4)]
    extended = sweep_points("+experiment=ch5_m2_noise", "store.n=10,20,30")
    assert len(extended) == 3 * 6
    quick20 = sweep_points("+experiment=ch5_m2_rotation", "budget=quick", "store.n=20")
    assert len(quick20) == 42 and axis(quick20, lambda c: c.store.n) == [20]


def test_quick_sizes_come_from_the_experiment_and_the_command_line_wins():
    (p,) = sweep_points("+experiment=ch4_lattice", "budget=quick", "store.n=10")
    assert (p.cfg.budget.episodes, p.cfg.budget.turns, p.cfg.trials) == (20, 50_000, 3)
    (p,) = sweep_points("+experiment=ch4_lattice", "budget=quick", "store.n=10",
                        "budget.turns=123", "trials=1")
    assert (p.cfg.budget.episodes, p.cfg.budget.turns, p.cfg.trials) == (20, 123, 1)


def test_thesis_and_quick_points_never_share_a_run_key():
    thesis = {p.run_key for p in sweep_points("+experiment=ch5_m1_noise")}
    quick = {p.run_key for p in sweep_points("+experiment=ch5_m1_noise", "budget=quick")}
    assert not thesis & quick
