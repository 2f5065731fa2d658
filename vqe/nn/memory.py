"""Resident memory of building one search structure, measured in a fresh child process.

``nbytes`` counts a structure's own arrays; this checks that count against what the operating
system sees (issue 5, item 3: "memory is measured, not estimated"). The child loads the site set,
builds the method once on a tiny set (so that compiled code and imports are already resident),
then records its resident set size (RSS), resets the kernel's peak-RSS mark
(``/proc/self/clear_refs``, Linux), builds the real structure, and reports:

- ``rss_bytes``: RSS after the build minus RSS before it (what the structure keeps);
- ``peak_rss_bytes``: peak RSS during the build minus RSS before it (keeps + build temporaries).
  Where the peak mark cannot be reset it falls back to ``getrusage`` (peak since the child
  started, which may hide a build smaller than earlier temporaries) and says so in ``peak_source``.

Both are page-granular (4 KiB) and include allocator slack, so they are meaningful for
structures of a few MiB or more.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile

import numpy as np


def _status_kib(field: str) -> int | None:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _child(spec: dict) -> dict:
    from vqe.nn import make_method

    sites = np.load(spec["sites"])
    warm = make_method(spec["method"], **spec.get("params", {}))
    warm.build(sites[: min(8, len(sites))]).query(sites[:2])
    del warm
    before = _status_kib("VmRSS")
    reset = _reset_peak()
    peak_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    method = make_method(spec["method"], **spec.get("params", {})).build(sites)
    after = _status_kib("VmRSS")
    hwm = _status_kib("VmHWM") if reset else None
    if hwm is not None:
        peak, source = hwm, "VmHWM"
    else:
        peak = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, peak_before)
        source = "ru_maxrss"
    return {
        "rss_bytes": (after - before) * 1024,
        "peak_rss_bytes": (peak - before) * 1024,
        "nbytes": method.nbytes,
        "peak_source": source,
    }


def measure_build_rss(method: str, sites: np.ndarray, params: dict | None = None,
                      timeout: float = 1800.0) -> dict:
    """Build ``method`` (constructor ``params``) over ``sites`` in a child process; return
    rss_bytes, peak_rss_bytes (bytes), nbytes (the structure's own count, same build) and
    peak_source. The sites reach the child through a temporary .npy file."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    with tempfile.TemporaryDirectory(prefix="vqe-nn-rss-") as tmp:
        path = os.path.join(tmp, "sites.npy")
        np.save(path, np.ascontiguousarray(sites, dtype=np.float64))
        spec = {"method": method, "params": params or {}, "sites": path}
        proc = subprocess.run([sys.executable, "-m", "vqe.nn.memory", json.dumps(spec)],
                              capture_output=True, text=True, timeout=timeout, env=env,
                              check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"memory child failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    print(json.dumps(_child(json.loads(sys.argv[1]))))
