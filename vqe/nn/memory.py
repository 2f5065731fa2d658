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

A fresh child costs a Python start and the imports (2-4 s a measurement on this machine,
1400 of them in ch3_nn's thesis grid). :class:`ForkServer` (``nn.protocol=min``) pays that
once per worker: a server process imports everything and builds every method once on a tiny
set, then forks one child per measurement, which measures exactly as a fresh child does (the
server itself never builds a real structure, so its heap holds no freed pages that a build
could reuse unseen).
"""

from __future__ import annotations

import atexit
import json
import os
import resource
import select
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


def _child_env() -> dict:
    return dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")


def measure_build_rss(method: str, sites: np.ndarray, params: dict | None = None,
                      timeout: float = 1800.0, forked: bool = False) -> dict:
    """Build ``method`` (constructor ``params``) over ``sites`` in a child process; return
    rss_bytes, peak_rss_bytes (bytes), nbytes (the structure's own count, same build) and
    peak_source. The sites reach the child through a temporary .npy file. ``forked``: the
    child is forked from this process's :class:`ForkServer` (started on first use) instead of
    started fresh."""
    with tempfile.TemporaryDirectory(prefix="vqe-nn-rss-") as tmp:
        path = os.path.join(tmp, "sites.npy")
        np.save(path, np.ascontiguousarray(sites, dtype=np.float64))
        spec = {"method": method, "params": params or {}, "sites": path}
        if forked:
            return ForkServer.shared().measure(spec, timeout)
        proc = subprocess.run([sys.executable, "-m", "vqe.nn.memory", json.dumps(spec)],
                              capture_output=True, text=True, timeout=timeout,
                              env=_child_env(), check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"memory child failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _warm_every_method() -> None:
    """Build and query every available method once on a tiny set (imports, compiled code)."""
    from vqe.nn import make_method
    from vqe.nn.config import NN_METHODS

    tiny = np.random.default_rng(0).random((8, 2))
    for name in NN_METHODS:
        try:
            make_method(name).build(tiny).query(tiny[:2])
        except ImportError:  # the grid index unavailable here: its children will say so
            pass


def _serve() -> None:
    """The server's loop (``python -m vqe.nn.memory --serve``): one JSON spec a line on stdin,
    each measured by :func:`_child` in a forked child; one JSON line back on stdout (``error``
    holding the child's failure). Ends when stdin closes (its worker is gone)."""
    _warm_every_method()
    print(json.dumps({"ready": os.getpid()}), flush=True)
    for line in sys.stdin:
        read_end, write_end = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: measure, report, leave without the parent's atexit work
            os.close(read_end)
            try:
                out = json.dumps(_child(json.loads(line)))
            except BaseException as err:  # noqa: BLE001 - reported to the worker
                out = json.dumps({"error": f"{type(err).__name__}: {err}"})
            os.write(write_end, out.encode())
            os._exit(0)
        os.close(write_end)
        chunks = []
        while chunk := os.read(read_end, 1 << 16):
            chunks.append(chunk)
        os.close(read_end)
        _, status = os.waitpid(pid, 0)
        reply = b"".join(chunks).decode() or json.dumps(
            {"error": f"the child died (wait status {status})"})
        print(reply, flush=True)


class ForkServer:
    """A warm process forking one measuring child per request (module docstring): started
    by :meth:`shared` once per process that asks (a sweep's worker), stopped when that process
    exits (or by :meth:`close`)."""

    _shared: ForkServer | None = None

    def __init__(self, timeout: float = 600.0):
        self.proc = subprocess.Popen([sys.executable, "-m", "vqe.nn.memory", "--serve"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     env=_child_env())
        ready = self._reply(timeout)
        if "ready" not in ready:
            raise RuntimeError(f"memory fork server did not start: {ready}")

    @classmethod
    def shared(cls) -> ForkServer:
        """This process's server, started on first use (and again if it died)."""
        if cls._shared is None or cls._shared.proc.poll() is not None:
            cls._shared = cls()
            atexit.register(cls._shared.close)
        return cls._shared

    def _reply(self, timeout: float) -> dict:
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        line = self.proc.stdout.readline() if ready else ""
        if not line:
            self.close()
            raise RuntimeError("memory fork server: no answer" + (
                f" within {timeout:g} s" if not ready else " (it died)"))
        return json.loads(line)

    def measure(self, spec: dict, timeout: float = 1800.0) -> dict:
        """:func:`_child`'s result for ``spec``, measured in a forked child."""
        self.proc.stdin.write(json.dumps(spec) + "\n")
        self.proc.stdin.flush()
        out = self._reply(timeout)
        if "error" in out:
            raise RuntimeError(f"memory child failed: {out['error'][-500:]}")
        return out

    def close(self) -> None:
        """Stop the server (its stdin closes; killed if it does not leave within 10 s)."""
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if ForkServer._shared is self:
            ForkServer._shared = None


if __name__ == "__main__":
    if sys.argv[1:] == ["--serve"]:
        _serve()
    else:
        print(json.dumps(_child(json.loads(sys.argv[1]))))
