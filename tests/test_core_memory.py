"""Store bytes are measured memory: the Q-Table's byte count against the resident memory it adds
(resident now, after the trial's turns: not the high-water mark)."""

import json
import subprocess
import sys

CODE = """
import json, os
from vqe.config import BudgetConfig, EnvConfig, RunConfig, StoreConfig
from vqe.stores import store_nbytes
from vqe.trial import TrialRunner
def rss():  # resident bytes now (not the high-water mark, which a compile may have set)
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
def cfg(n_baits, n):
    return RunConfig(env=EnvConfig(name="baitworld", n_actions=3, n_baits=n_baits),
                     store=StoreConfig(name="lattice", n=n), budget=BudgetConfig(1, 2000))
TrialRunner(cfg(1, 4), 0).run(2000)  # load the compiled kernels first
before = rss()
runner = TrialRunner(cfg(3, 12), 0)  # 6-D, 12^6 cells: about 96 MB
runner.run(2000)
print(json.dumps({"growth": rss() - before, "store_bytes": store_nbytes(runner.store)}))
"""


def test_q_table_bytes_match_the_resident_memory_it_adds():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True,
                         check=True).stdout
    m = json.loads(out.strip().splitlines()[-1])
    q_bytes = 12**6 * 3 * 8  # written in full by the initial Q values, so resident
    assert m["store_bytes"] >= 12**6 * 32
    # resident growth lies between the Q values (always touched) and the allocated bytes (the
    # visit counters are zero pages until a cell is visited); 16 MB covers interpreter churn
    assert 0.9 * q_bytes <= m["growth"] <= 1.2 * m["store_bytes"] + 16 * 2**20, m
