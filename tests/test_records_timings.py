"""<results_dir>/timings.json (vqe.records.timings): wall seconds per experiment of one run."""

import json
import subprocess
import sys

import pytest

from vqe.records import timings


def test_a_run_starts_the_file_and_adds_each_experiment(tmp_path):
    path = tmp_path / "deep" / "timings.json"
    timings.start(path, "thesis")
    data = json.loads(path.read_text())
    assert data["experiments"] == {} and data["total_s"] == 0.0 and data["budget"] == "thesis"
    assert data["machine"]["cpus"] >= 1 and data["date"].endswith("Z")
    timings.add(path, "ch2_qblock", 12.34)
    timings.add(path, "ch3_nn", 100.0)
    timings.add(path, "ch2_qblock", 10.0)  # a rerun replaces its entry
    data = json.loads(path.read_text())
    assert data["experiments"] == {"ch2_qblock": 10.0, "ch3_nn": 100.0}
    assert data["total_s"] == 110.0 and set(data["load_average"]) == {"ch2_qblock", "ch3_nn"}
    timings.start(path, "quick")  # the next run starts over
    assert json.loads(path.read_text())["experiments"] == {}


def test_run_times_a_command_and_keeps_its_exit_status(tmp_path):
    path = tmp_path / "timings.json"  # no file yet: the first entry starts one
    sleep = [sys.executable, "-c", "import time; time.sleep(0.3)"]
    assert timings.main(["run", str(path), "ch5_m2_noise", "--", *sleep]) == 0
    wall = json.loads(path.read_text())["experiments"]["ch5_m2_noise"]
    assert 0.3 <= wall < 30
    fail = [sys.executable, "-c", "raise SystemExit(3)"]
    assert timings.main(["run", str(path), "ch4_radius", "--", *fail]) == 3
    assert "ch4_radius" not in json.loads(path.read_text())["experiments"]  # failed: not timed


def test_the_command_line_as_the_makefile_calls_it(tmp_path):
    path = tmp_path / "t.json"
    cmd = [sys.executable, "-m", "vqe.records.timings"]
    subprocess.run([*cmd, "start", str(path), "--budget", "quick"], check=True)
    subprocess.run([*cmd, "run", str(path), "x", "--", sys.executable, "-c", "pass"], check=True)
    data = json.loads(path.read_text())
    assert list(data["experiments"]) == ["x"] and data["budget"] == "quick"
    with pytest.raises(SystemExit):
        timings.main(["run", str(path), "y"])  # no command
