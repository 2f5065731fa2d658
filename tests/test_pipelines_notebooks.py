"""The notebooks execute on quick-budget records (synthetic, with an MLflow store) and are stored
without outputs."""

from pathlib import Path

import nbformat
import pytest
import synthetic
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NAMES = ("explore_records.ipynb", "partitions.ipynb", "agent_on_your_env.ipynb")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("nb")
    synthetic.write_all(root, trials=3, episodes=4, budget="quick", angle_step=45,
                        experiments=["ch4_lattice", "ch4_radius", "ch5_m2_noise",
                                     "ch7_integration"])
    import mlflow

    previous = mlflow.get_tracking_uri()
    mlflow.set_tracking_uri(f"sqlite:///{root / 'mlflow.db'}")
    try:
        mlflow.set_experiment("ch4_lattice")
        with mlflow.start_run(run_name="synthetic"):
            mlflow.log_params({"store.n": 10, "budget": "quick"})
            mlflow.log_metric("final_rewards", 1500.0)
    finally:
        mlflow.set_tracking_uri(previous)
    return root


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", NAMES)
def test_notebook_executes(results, name, monkeypatch, tmp_path):
    monkeypatch.setenv("VQE_RESULTS", str(results))
    monkeypatch.setenv("VQE_FIGURES", str(tmp_path / "figures"))
    monkeypatch.setenv("VQE_NB_EPISODES", "15")  # agent_on_your_env: a few episodes
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(NOTEBOOKS)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)  # it drew something
    if name == "explore_records.ipynb":
        text = " ".join(str(o.get("data", {}).get("text/plain", "")) for o in outputs)
        assert "synthetic" in text  # the MLflow run was read
        assert "C10" in text  # the claims table


@pytest.mark.parametrize("name", NAMES)
def test_notebooks_are_stored_without_outputs(name):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None
