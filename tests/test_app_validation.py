"""Validation before anything runs (issue 3, item 2; issue 14, items 3 and 5): a bad
configuration exits with status 2 and one line on stderr naming the key and what is allowed;
no file or folder is written (no results dir, no mlflow.db, no Hydra output dir)."""

from __future__ import annotations

import dataclasses
import sys
import typing

import pytest
from test_sweep_faults import cli

from vqe.config import RunConfig

CASES = [
    # (overrides, text the one line must contain)
    (["learner.foo=1"], "unknown key 'learner.foo': allowed keys are alpha, gamma, epsilon"),
    (["learner.epsilon=abc"], "learner.epsilon: Value 'abc' of type 'str' could not be"),
    (["store.n=ten"], "store.n: Value 'ten'"),
    (["learner.epsilon=1.5"], "learner.epsilon=1.5 is out of range: allowed [0, 1]"),
    (["learner.epsilon=-0.1"], "learner.epsilon=-0.1 is out of range: allowed [0, 1]"),
    (["learner.alpha=0"], "learner.alpha=0.0 is out of range: allowed (0, 1]"),
    (["learner.alpha=1.5"], "learner.alpha=1.5 is out of range: allowed (0, 1]"),
    (["learner.gamma=1"], "learner.gamma=1.0 is out of range: allowed [0, 1)"),
    (["store.n=0"], "store.n=0 is out of range: allowed >= 1"),
    (["store=radius", "store.radius=0"], "store.radius=0.0 is out of range: allowed > 0"),
    (["env.n_actions=1"], "env.n_actions=1 is out of range: allowed >= 2"),
    (["budget.turns=0"], "budget.turns=0 is out of range: allowed >= 1"),
    (["trials=0"], "trials=0 is out of range: allowed >= 1"),
    (["+experiment=ch9_nothing"], "unknown experiment 'ch9_nothing': available beyond_acrobot, "
     "beyond_cartpole, beyond_mountaincar, beyond_pendulum, ch2_qblock"),
    (["experiment=ch9_nothing"], "unknown experiment 'ch9_nothing': available beyond_acrobot, "
     "beyond_cartpole, beyond_mountaincar, beyond_pendulum, ch2_qblock"),
    (["store=kdtree"], "unknown store 'kdtree': available"),
    (["launcher.backend=ray"], "launcher.backend='ray' is out of range: allowed loky"),
    (["launcher.backend=dask"], "launcher.address: required for launcher.backend=dask"),
    # sweeps: one bad point stops the whole sweep before its first trial
    (["-m", "learner.epsilon=0.5,1.5"], "learner.epsilon=1.5 is out of range"),
    (["-m", "store.n=10,abc"], "store.n: Value 'abc'"),
    (["-m", "+experiment=ch5_m2_noise", "store.noise=0,-1"], "store.noise=-1.0 is out of range"),
    (["-m", "+experiment=ch5_m2_noise", "store.nois=1,2"], "unknown key 'store.nois'"),
    (["-m", "+experiment=ch4_lattice,ch9_nothing"], "unknown experiment 'ch9_nothing'"),
    # issue 14: every group's ranges at composition, not when a trial starts
    (["store.adapt.lbg_step=2.0"], "store.adapt.lbg_step=2.0 is out of range: allowed (0, 1]"),
    (["store.adapt.first_scope=bogus"],
     "store.adapt.first_scope='bogus' is out of range: allowed final | path"),
    (["store.adapt.stv_point=top"], "store.adapt.stv_point='top' is out of range: allowed mid"),
    (["store.adapt.next_filter=some"], "store.adapt.next_filter='some' is out of range"),
    (["store.adapt.chunk=0"], "store.adapt.chunk=0 is out of range: allowed >= 1"),
    (["env=cartpole", "store=addition", "store.adapt.vote=best"],
     "store.adapt.vote='best' is out of range: allowed mean | terminated | all"),
    (["store.adapt.merge_min_added=100"],
     "store.adapt.merge_min_added=100 is out of range: allowed >= store.adapt.merge_target"),
    (["+store.adapt.ratio_by_actions.4=-0.5"],
     "store.adapt.ratio_by_actions.4=-0.5 is out of range: allowed >= 0"),
    (["nn.lsh_width=0"], "nn.lsh_width=0.0 is out of range: allowed > 0"),
    (["launcher.n_jobs=0"], "launcher.n_jobs=0 is out of range"),
    # nan and inf: one line naming the key, not a JSON error after composing
    (["store.noise=inf"], "store.noise=inf is out of range: allowed a finite number"),
    (["-m", "+experiment=ch5_m2_noise", "store.noise=0,nan"], "store.noise=nan is out of range"),
    (["+store.adapt.ratio_by_actions.6=inf"], "store.adapt.ratio_by_actions.6=inf is out of"),
    # what the records and the turn loop hold
    (["-m", "seed=0,1,99999999999999999999999"],
     "seed=99999999999999999999999 is out of range: allowed 0..9223372036854775807"),
    (["seed=-1"], "seed=-1 is out of range: allowed 0..9223372036854775807"),
    (["budget.turns=1e20"], "budget.turns: Value '1e+20' of type 'float' could not be"),
    (["budget.turns=100000000000000000000"], "budget.turns=100000000000000000000 is out of "
     "range: allowed <= 461168601842738790 at budget.episodes=20"),
    (["trials=3000000000"], "trials=3000000000 is out of range: allowed <= 2147483647"),
    (["store.memory_budget=99999999999999999999"],
     "store.memory_budget=99999999999999999999 is out of range: allowed a 64-bit integer"),
    # keys that depend on each other
    (["env=baitworld", "env.n_baits=2", "store=vqe", "store.angle=30"],
     "store.angle=30.0 is out of range: allowed a multiple of 360 in env=baitworld's 4 dim"),
    (["store=qblock", "store.n=40000"], "store.n=40000 is out of range: allowed <= 32767"),
    (["env.reward_radius=150"], "env.reward_radius=150.0 is out of range: allowed < env.arena"),
    (["env=model1", "env.bait_half=100"], "env.bait_half=100.0 is out of range"),
    # memory known from the configuration
    (["store=vqe", "store.n=30000"], "store=vqe needs 318 GiB (341133554440 bytes) for "
     "900000000 sites (store.n=30000 per dimension, 2 dimensions), over store.memory_budget="),
    (["store=integration", "env=baitworld", "env.n_baits=4"], "store.adapt.temp_n=10 per "
     "dimension in 8 dimensions"),
    (["store=addition", "store.adapt.blocks=100000"], "(store.adapt.blocks=100000), over "
     "store.memory_budget=4294967296 bytes"),
    # one sweep, one destination
    (["-m", "results_dir=A,B"], "results_dir: one value per sweep, got 2"),
    (["-m", "mlflow_uri=sqlite:///a.db,sqlite:///b.db"], "mlflow_uri: one value per sweep"),
    (["-m", "launcher.n_jobs=1,2"], "launcher.n_jobs: one value per sweep"),
    # an override that no point reads (vqe.reads) would change nothing: refused
    (["store.angle=5"], "store.angle: no point of this sweep reads it (env=model2 "
                        "store=lattice); it is read with store=vqe"),
    (["env.n_baits=3"], "env.n_baits: no point of this sweep reads it (env=model2 "
                        "store=lattice); it is read with env=baitworld"),
    (["-m", "store=lattice,qblock", "store.angle=0,5"], "store.angle: no point of this sweep"),
    (["-m", "+experiment=ch5_m2_noise", "learner.temperature=0.5"],
     "learner.temperature: no point of this sweep reads it (env=model2 store=vqe); it is read "
     "with learner.policy=softmax"),
    (["-m", "+experiment=ch6_m1_addition", "store.adapt.blocks=10"],
     "it is read with store=addition|integration with env=model2"),
    (["nn.method=kdtree"], "nn.method: no point of this sweep reads it"),
]


def split(overrides):
    return [o for o in overrides if o == "-m"], [o for o in overrides if o != "-m"]


@pytest.mark.parametrize(("overrides", "message"), CASES, ids=[" ".join(c[0]) for c in CASES])
def test_bad_configuration_is_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys,
                                                          overrides, message):
    """In-process through vqe.app.main, the function behind ``python -m vqe``."""
    from vqe.app import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["vqe"])
    flags, rest = split(overrides)
    assert main([*flags, f"results_dir={tmp_path / 'results'}", *rest]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("vqe: error: ") and message in lines[0], lines[0]
    assert list(tmp_path.iterdir()) == []  # no results_dir, nothing in the current directory


def case(override: str) -> int:
    """The index of the first case with this override."""
    return next(i for i, (overrides, _) in enumerate(CASES) if override in overrides)


# a few of each kind, issue 14's included
CLI_CASES = [0, 3, 13, 18] + [case(o) for o in ("seed=0,1,99999999999999999999999",
                                                "store.noise=inf", "store.adapt.lbg_step=2.0",
                                                "results_dir=A,B", "store.angle=5")]


@pytest.mark.parametrize("index", CLI_CASES)
def test_the_command_line_reports_the_same(tmp_path, index):
    """A few of the cases as real ``python -m vqe`` processes."""
    overrides, message = CASES[index]
    flags, rest = split(overrides)
    proc = cli(*flags, f"results_dir={tmp_path / 'results'}", *rest, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert list(tmp_path.iterdir()) == []


def schema_fields(cls, prefix=""):
    """(dotted key, type) of every field of the schema, from the dataclasses themselves."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            yield from schema_fields(hints[f.name], f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", hints[f.name]


FLOAT_KEYS = [k for k, t in schema_fields(RunConfig) if t is float]
# a mapping's float values (store.adapt.ratio_by_actions): a new entry of each such mapping
FLOAT_KEYS += [f"+{k}.4" for k, t in schema_fields(RunConfig)
               if typing.get_origin(t) is dict and typing.get_args(t)[1] is float]


def test_the_walk_covers_every_group():
    assert len(FLOAT_KEYS) >= 33  # 33 today; a new float field joins by itself
    groups = {k.lstrip("+").rsplit(".", 1)[0] for k in FLOAT_KEYS}
    assert groups == {"env", "store", "store.adapt", "store.adapt.ratio_by_actions", "learner",
                      "nn"}


@pytest.fixture(scope="module")
def compose_run_config():
    """Composition as ``python -m vqe -m`` does it for each job (vqe.sweep.compose.Composer:
    Hydra's path for ``+key=...``, the plain-value path for the others)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from vqe.app import CONF_DIR, register
    from vqe.sweep.compose import Composer

    register()
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        master = compose("config", return_hydra_config=True)
        composer = Composer(GlobalHydra.instance().config_loader(), master)
    return lambda overrides: composer.point(overrides).cfg


@pytest.mark.parametrize("key", FLOAT_KEYS)
def test_nan_and_inf_are_refused_in_every_float_field(compose_run_config, key):
    from vqe.config import ConfigError

    compose_run_config([])  # the defaults compose
    name = key.lstrip("+")
    for bad, shown in (("nan", "nan"), ("inf", "inf"), ("-inf", "-inf")):
        with pytest.raises(ConfigError) as err:
            compose_run_config([f"{key}={bad}"])
        msg = str(err.value)
        assert "\n" not in msg
        assert msg == f"{name}={shown} is out of range: allowed a finite number (no nan, no inf)"


def test_an_unsafe_experiment_name_is_refused_before_anything_is_written(tmp_path,
                                                                         monkeypatch, capsys):
    """``experiment: x/../../..`` in a config file would put records outside results_dir."""
    from vqe.app import main

    conf = tmp_path / "conf" / "experiment"
    conf.mkdir(parents=True)
    (conf / "escape.yaml").write_text("# @package _global_\nexperiment: x/../../..\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["vqe"])
    for flags in ([], ["-m"]):
        assert main([*flags, f"hydra.searchpath=[file://{tmp_path / 'conf'}]",
                     "+experiment=escape", f"results_dir={tmp_path / 'deep' / 'results'}",
                     "budget=quick", "launcher.backend=serial"]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1, lines
        assert lines[0].startswith("vqe: error: experiment='x/../../..' is out of range: "
                                   "allowed a name of letters, digits"), lines[0]
        assert sorted(p.name for p in tmp_path.iterdir()) == ["conf"]


@pytest.mark.parametrize("experiment, run_key", [("x/../..", "k"), ("..", "k"), ("e", ".."),
                                                 ("e", "a/b"), ("", "k")])
def test_record_paths_refuse_a_part_that_leaves_its_folder(tmp_path, experiment, run_key):
    """Defence in depth: the record layout itself refuses such names."""
    from vqe.records.paths import RecordPaths

    paths = RecordPaths.of(tmp_path)
    for where in (paths.point, paths.lock, paths.snapshots):
        with pytest.raises(ValueError, match="is not a single path part"):
            where(experiment, run_key)
    assert paths.point("ch4_lattice", "ab12").parent.parent == tmp_path / "runs"


def test_run_sweep_refuses_points_that_do_not_share_a_destination(tmp_path):
    """The Python API's door: hand-built points with two results dirs write nothing."""
    from test_sweep_faults import tiny

    from vqe.config import ConfigError
    from vqe.sweep import Point, run_sweep

    points = [Point(tiny(tmp_path / "A"), ("store.n=4",)),
              Point(tiny(tmp_path / "B", store__n=6), ("store.n=6",))]
    with pytest.raises(ConfigError, match=r"^results_dir: one value per sweep, got 2 \("):
        run_sweep(points)
    assert list(tmp_path.iterdir()) == []
