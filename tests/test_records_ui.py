"""The MLflow UI as a person meets it (issue 16 item 3): ``python -m vqe.records.ui`` over a
results dir copied elsewhere (the original deleted), opened in a real headless browser
(Debian's chromium and chromedriver, driven by Selenium): the experiment's runs table lists
the sweep and its points by name, a point's page plots its per-episode ``reward_mean`` with
the values of the records, and its artifacts are served from the copy.

Needs ``apt-get install chromium chromium-driver`` (.ci/run installs them); without them the
test skips, except under CI (``CI`` set), where it fails."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import urllib.request

import numpy as np
import pyarrow.parquet as pq
import pytest
from test_records_mlflow import (  # noqa: F401 - template: a fixture
    free_port,
    store_from,
    template,
    wait_until_up,
)
from test_sweep_faults import grid

from vqe.records.paths import RecordPaths
from vqe.sweep import run_sweep

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
WAIT = 120  # seconds the UI may take to show a page on a loaded 2-core machine


def browser():
    """A headless chromium under Selenium, or a skip (a failure under CI) saying what lacks."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError as err:
        missing = f"selenium is not installed ({err}; it is in the dev extra)"
    else:
        missing = "" if chromium and driver else (
            "chromium or chromedriver is not installed (apt-get install chromium "
            "chromium-driver)")
    if missing:
        if os.environ.get("CI"):
            pytest.fail(f"CI must run the browser test: {missing}")
        pytest.skip(missing)
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1400,1000", "--no-first-run"):
        options.add_argument(arg)
    return webdriver.Chrome(options=options, service=Service(driver))


def body_text(driver) -> str:
    from selenium.webdriver.common.by import By

    return driver.find_element(By.TAG_NAME, "body").text


def until(driver, check, what: str):
    from selenium.webdriver.support.ui import WebDriverWait

    try:
        return WebDriverWait(driver, WAIT, poll_frequency=0.5).until(lambda d: check(d))
    except Exception as err:  # noqa: BLE001 - say what was on the page
        raise AssertionError(f"the UI never showed {what}; the page read:\n"
                             f"{body_text(driver)[:2000]}") from err


@pytest.fixture
def ui(tmp_path, template):  # noqa: F811
    """A sweep's results dir, copied to another folder and the original removed, served by
    ``python -m vqe.records.ui``: yields (base URL, the copy, the points, printed lines)."""
    made = tmp_path / "made" / "results"
    store_from(template, made)
    points = grid(made, ns=(4, 6), trials=3)
    summary = run_sweep(points, tracking=True)
    assert summary.success, summary.tracking_errors
    copy = tmp_path / "elsewhere" / "results"
    shutil.copytree(made, copy)
    for store in copy.glob("mlflow.db*"):  # the store (and its WAL) names no path of the original
        assert str(made).encode() not in store.read_bytes(), store
    shutil.rmtree(tmp_path / "made")
    port = free_port()
    log = open(tmp_path / "ui.log", "w+")
    proc = subprocess.Popen([sys.executable, "-m", "vqe.records.ui", str(copy), "--port",
                             str(port), "--workers", "1"], cwd=tmp_path, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    try:
        wait_until_up(base, proc, tmp_path / "ui.log", WAIT)
        yield base, copy, points, (tmp_path / "ui.log").read_text().splitlines()
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=60)
        log.close()


@pytest.mark.slow
def test_the_ui_shows_the_runs_and_a_points_curve_from_a_copied_results_dir(ui):
    from mlflow.tracking import MlflowClient
    from selenium.webdriver.common.by import By

    base, copy, points, printed = ui
    client = MlflowClient(f"sqlite:///{copy}/mlflow.db")
    exp = client.get_experiment_by_name("tiny")
    runs_url = f"{base}/#/experiments/{exp.experiment_id}/runs?workflowType=machine_learning"
    assert any(line.split() == ["tiny", runs_url] for line in printed), printed
    p = points[0]
    (child,) = client.search_runs([exp.experiment_id], f"tags.`vqe.run_key` = '{p.run_key}'")
    assert child.info.run_name == "tiny n=4"
    table = pq.read_table(RecordPaths.of(copy).point("tiny", p.run_key)).to_pandas()
    want = table.pivot(index="trial", columns="episode", values="rewards").to_numpy(float)

    driver = browser()
    try:
        # the experiment opens on its runs table: the sweep's run, then its points
        driver.get(runs_url)
        until(driver, lambda d: "tiny sweep: thesis, 2 points" in body_text(d), "the sweep run")
        expand = driver.find_elements(
            By.CSS_SELECTOR, "[data-component-id*='runnamecellrenderer'], "
                             "[data-testid*='runnamecellrenderer']")
        assert expand, "no expander next to the sweep run"
        expand[0].click()
        until(driver, lambda d: {"tiny n=4", "tiny n=6"} <= set(body_text(d).splitlines()),
              "the two point runs under the sweep run")
        # a point's page plots its per-episode reward_mean: the values of the records
        driver.get(f"{base}/#/experiments/{exp.experiment_id}/runs/{child.info.run_id}/"
                   "model-metrics?workflowType=machine_learning")
        traces = until(driver, lambda d: d.execute_script(
            "return Array.from(document.querySelectorAll('.js-plotly-plot'))"
            ".flatMap(p => (p.data || []).map(t => ({name: t.name, key: t.metricKey,"
            " x: Array.from(t.x || []), y: Array.from(t.y || [])})))"
            ".filter(t => t.key === 'reward_mean')"), "a reward_mean chart")
        for curve in traces:  # the chart's line (and its markers' trace)
            assert curve["name"] == "tiny n=4"
            assert [int(x) for x in curve["x"]] == list(range(p.cfg.budget.episodes))
            np.testing.assert_allclose(curve["y"], want.mean(0), rtol=1e-12)
    finally:
        driver.quit()
    # its artifacts come from the copy, through the UI's server
    with urllib.request.urlopen(f"{base}/get-artifact?path=learning_curve.png&run_uuid="
                                f"{child.info.run_id}", timeout=30) as r:
        png = r.read()
    on_disk = (copy / "mlartifacts" / "tiny" / child.info.run_id / "artifacts"
               / "learning_curve.png")
    assert png == on_disk.read_bytes() and png[:4] == b"\x89PNG"
