"""``pip install`` gives a working tool (issue 16, item 1): the sdist and the wheel built from
it carry the configs, the pipelines and the Hydra plugins; installed (not editable) into a fresh
venv and run from a folder outside the checkout, ``vqe --help``, Hydra's shell completion, a tiny
sweep and the pipelines' report on its records all work."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# what a source tree copy leaves out: checkouts' state, environments, caches, records
IGNORE = shutil.ignore_patterns(".git", ".venv", "results", ".numba_cache", "__pycache__",
                                ".pytest_cache", ".ruff_cache", "build", "dist", "*.egg-info",
                                "outputs", "multirun", ".ipynb_checkpoints")


def run(*args, cwd, env=None, timeout=600) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, f"{args}: {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


def build(tmp: Path) -> tuple[Path, Path]:
    """The sdist of a copy of the checkout (no build files land in the checkout), and the
    wheel built from that sdist, as ``python -m build`` makes them; no network (the build
    backend is the installed setuptools, a dev dependency)."""
    src = tmp / "src"
    shutil.copytree(REPO, src, symlinks=True, ignore=IGNORE)
    dist = tmp / "dist"
    code = ("import sys; from setuptools import build_meta as b; "
            "print(b.build_sdist(sys.argv[1]))")
    name = run(sys.executable, "-c", code, dist, cwd=src).stdout.strip().splitlines()[-1]
    sdist = dist / name
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
        "-q", "-w", dist, sdist, cwd=tmp)
    (wheel,) = dist.glob("vqe-*.whl")
    return sdist, wheel


def fresh_venv(tmp: Path, wheel: Path) -> Path:
    """A new venv holding the wheel installed non-editable; its dependencies are this
    environment's (a .pth line: the same wheels, nothing downloaded). Its bin/ folder."""
    venv = tmp / "venv"
    run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=tmp)
    site = Path(run(venv / "bin" / "python", "-c", "import sysconfig; "
                    "print(sysconfig.get_paths()['purelib'])", cwd=tmp).stdout.strip())
    deps = [p for p in sys.path if Path(p).name == "site-packages"] or [
        sysconfig.get_paths()["purelib"]]
    (site / "dependencies.pth").write_text("".join(f"{p}\n" for p in deps))
    run(sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install", "-q",
        "--no-deps", "--no-index", wheel, cwd=tmp)
    return venv / "bin"


@pytest.mark.slow
def test_the_installed_wheel_is_a_working_tool_outside_the_checkout(tmp_path):
    sdist, wheel = build(tmp_path)
    with tarfile.open(sdist) as tar:
        in_sdist = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    with zipfile.ZipFile(wheel) as z:
        in_wheel = set(z.namelist())
    for name in ("vqe/conf/config.yaml", "vqe/conf/experiment/ch5_m2_rotation.yaml",
                 "vqe/conf/hydra/launcher/vqe.yaml", "vqe/pipelines/__main__.py",
                 "hydra_plugins/vqe_sweep/vqe_sweep.py"):
        assert name in in_sdist and name in in_wheel, name
    assert not any(n.startswith(("pipelines/", "conf/", "tests/")) for n in in_wheel)
    assert "hydra_plugins/__init__.py" not in in_wheel  # a namespace package, shared
    assert sum(n.endswith(".yaml") for n in in_wheel) == sum(
        1 for _ in (REPO / "vqe" / "conf").rglob("*.yaml"))

    bin_dir = fresh_venv(tmp_path, wheel)
    away = tmp_path / "elsewhere"  # not the checkout: nothing of it on the path
    away.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "numba"), MLFLOW_DISABLE_TELEMETRY="true")
    py = bin_dir / "python"
    where = run(py, "-c", "import vqe, vqe.pipelines, hydra_plugins.vqe_sweep as p; "
                "print(vqe.__file__); print(p.__file__)", cwd=away, env=env).stdout.split()
    assert all(Path(f).is_relative_to(tmp_path / "venv") for f in where), where

    help_text = run(bin_dir / "vqe", "--help", cwd=away, env=env).stdout
    assert "== Configuration groups ==" in help_text and "experiment:" in help_text
    script = run(bin_dir / "vqe", "--shell-completion", "install=bash", cwd=away, env=env).stdout
    assert "complete -o nospace -o default -F hydra_bash_completion vqe" in script
    line = "vqe experiment=ch5_m2_r"
    choices = run(bin_dir / "vqe", "-sc", "query=bash", cwd=away,
                  env={**env, "COMP_LINE": line, "COMP_POINT": str(len(line))}).stdout.split()
    assert "experiment=ch5_m2_rotation" in choices and "experiment=ch5_m2_rotation360" in choices

    results = tmp_path / "results"
    run(bin_dir / "vqe", "-m", "store.n=3,4", "budget.episodes=1", "budget.turns=200",
        "trials=1", f"results_dir={results}", "launcher.backend=serial", cwd=away, env=env)
    points = sorted(results.glob("runs/adhoc/*.parquet"))
    assert len(points) == 2 and (results / "mlflow.db").is_file()
    assert len(list((results / "hydra" / "multirun").glob("*/[01]/.hydra/config.yaml"))) == 2
    run(py, "-m", "vqe.pipelines", "report", "--results", results, cwd=away, env=env)
    assert (results / "report.md").read_text().startswith("#")
    assert sorted(p.name for p in away.iterdir()) == []  # Hydra wrote under results_dir only
