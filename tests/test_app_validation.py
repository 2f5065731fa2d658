"""Validation before anything runs (issue 3, item 2): a bad configuration exits with status 2
and one line on stderr naming the key and what is allowed; no file or folder is written."""

from __future__ import annotations

import sys

import pytest
from test_sweep_faults import cli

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
    (["+experiment=ch9_nothing"], "unknown experiment 'ch9_nothing': available ch2_qblock"),
    (["experiment=ch4_lattice"], "select one with +experiment=<id>"),
    (["store=kdtree"], "unknown store 'kdtree': available"),
    (["launcher.backend=ray"], "launcher.backend='ray' is out of range: allowed loky"),
    (["launcher.backend=dask"], "launcher.address: required for launcher.backend=dask"),
    # sweeps: one bad point stops the whole sweep before its first trial
    (["-m", "learner.epsilon=0.5,1.5"], "learner.epsilon=1.5 is out of range"),
    (["-m", "store.n=10,abc"], "store.n: Value 'abc'"),
    (["-m", "+experiment=ch5_m2_noise", "store.noise=0,-1"], "store.noise=-1.0 is out of range"),
    (["-m", "+experiment=ch5_m2_noise", "store.nois=1,2"], "unknown key 'store.nois'"),
    (["-m", "+experiment=ch4_lattice,ch9_nothing"], "unknown experiment 'ch9_nothing'"),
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


@pytest.mark.parametrize("index", [0, 3, 13, 18, 23])
def test_the_command_line_reports_the_same(tmp_path, index):
    """A few of the cases as real ``python -m vqe`` processes."""
    overrides, message = CASES[index]
    flags, rest = split(overrides)
    proc = cli(*flags, f"results_dir={tmp_path / 'results'}", *rest, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert list(tmp_path.iterdir()) == []
