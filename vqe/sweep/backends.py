"""Where trials run: a common "submit, then collect whatever finished" face over three engines.

- ``serial``: in the driver process, one at a time (tests, debugging);
- ``loky``: joblib's loky process pool on this machine, ``n_jobs`` workers (-1: every core);
- ``dask``: a Dask distributed cluster at ``address`` (``tcp://HOST:PORT``); its workers must have
  the same ``vqe`` installed (and, for real runs, the same pinned environment).

Every engine runs the same :func:`vqe.sweep.work.execute`, so records do not depend on the
engine. A task whose worker died comes back as the exception instead of an Outcome.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Callable
from typing import Any

from vqe.config import BACKENDS, ConfigError
from vqe.sweep.preflight import EnvironmentFault
from vqe.validation import check_address

DASK_CONNECT_SECONDS = 10  # a scheduler that does not answer within this is not usable


class Pool:
    """Submit tasks by id; :meth:`collect` returns ``[(task_id, value or exception)]``."""

    capacity: int = 1  # tasks worth keeping in flight
    workers: int = 1  # parallel workers (the "cores" of the overhead benchmark)
    name: str = ""
    # True if an exception comes back only for the task that caused it. A loky pool breaks as
    # a whole when one worker dies (every task in flight fails), so the driver reruns those
    # tasks one at a time to find the culprit; Dask retries bystanders itself (KilledWorker).
    isolates_failures: bool = True

    def submit(self, task_id: int, fn: Callable, *args: Any) -> None:
        raise NotImplementedError

    def collect(self, timeout: float | None) -> list[tuple[int, Any]]:
        raise NotImplementedError

    def close(self) -> None:
        pass


class SerialPool(Pool):
    name = "serial"

    def __init__(self) -> None:
        self._done: list[tuple[int, Any]] = []

    def submit(self, task_id: int, fn: Callable, *args: Any) -> None:
        try:
            self._done.append((task_id, fn(*args)))
        except Exception as err:  # noqa: BLE001 - mirrors a pool returning the error
            self._done.append((task_id, err))

    def collect(self, timeout: float | None) -> list[tuple[int, Any]]:
        done, self._done = self._done, []
        return done


# Thread pools of native libraries (BLAS, OpenMP, numba's parallel layer) in worker processes:
# cores // workers threads each, unless the variable is set, as joblib's own loky backend does;
# else two workers on two cores would each start two BLAS threads (numpy's calls in a trial,
# brute-force search in ch3_nn) and the threads would fight over the cores.
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMBA_NUM_THREADS", "NUMEXPR_NUM_THREADS")


def thread_limits(workers: int) -> dict[str, str]:
    """The worker processes' thread-count variables for ``workers`` workers."""
    import joblib

    n = str(max(joblib.cpu_count() // max(workers, 1), 1))
    return {var: os.environ.get(var, n) for var in THREAD_VARS}


class LokyPool(Pool):
    name = "loky"
    isolates_failures = False

    def __init__(self, n_jobs: int) -> None:
        import joblib

        self.workers = joblib.cpu_count() if n_jobs in (-1, 0) else max(1, int(n_jobs))
        if n_jobs < -1:
            self.workers = max(1, joblib.cpu_count() + 1 + n_jobs)
        self.capacity = 2 * self.workers
        self._futures: dict[cf.Future, int] = {}

    def _executor(self):
        from joblib.externals.loky import get_reusable_executor

        # Returns the running pool, or a fresh one if a worker death broke it.
        return get_reusable_executor(max_workers=self.workers, timeout=60,
                                     env=thread_limits(self.workers))

    def submit(self, task_id: int, fn: Callable, *args: Any) -> None:
        self._futures[self._executor().submit(fn, *args)] = task_id

    def collect(self, timeout: float | None) -> list[tuple[int, Any]]:
        if not self._futures:
            return []
        done, _ = cf.wait(list(self._futures), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        out = []
        for fut in done:
            task_id = self._futures.pop(fut)
            err = fut.exception()
            out.append((task_id, err if err is not None else fut.result()))
        return out


DASK_MISSING = ("launcher.backend=dask: Dask's distributed package is not installed here: "
                "pip install 'vqe[dask]' (nothing was computed)")


def dask_client_class():
    """``distributed.Client``; an EnvironmentFault (one line, exit status 3) naming the extra
    to install when Dask is not installed (it is the ``vqe[dask]`` extra)."""
    try:
        from distributed import Client
    except ImportError as err:
        raise EnvironmentFault(DASK_MISSING) from err
    return Client


class DaskPool(Pool):
    name = "dask"

    def __init__(self, address: str) -> None:
        Client = dask_client_class()
        if not address:
            raise ConfigError("launcher.address: required for launcher.backend=dask "
                              "(tcp://HOST:PORT of the scheduler)")
        check_address(address)
        try:
            self.client = Client(address, set_as_default=False,
                                 timeout=f"{DASK_CONNECT_SECONDS}s")
        except OSError as err:  # TimeoutError included
            raise EnvironmentFault(
                f"launcher.address={address}: no Dask scheduler answers within "
                f"{DASK_CONNECT_SECONDS} s: start one (docs/sweeps.md, 'Where the work runs') "
                "or correct the address; nothing was computed") from err
        self.address = address
        self.workers = max(1, sum(self.client.nthreads().values()))
        self.capacity = 2 * self.workers
        self._futures: dict[Any, int] = {}

    def submit(self, task_id: int, fn: Callable, *args: Any) -> None:
        # pure=False: a fresh random key per task, so two sweeps on one cluster never share one.
        self._futures[self.client.submit(fn, *args, pure=False)] = task_id

    def collect(self, timeout: float | None) -> list[tuple[int, Any]]:
        from distributed import wait
        from distributed.client import FuturesCancelledError

        if not self._futures:
            return []
        try:
            with self.client.as_current():  # not the process's default client
                done, _ = wait(list(self._futures), timeout=timeout,
                               return_when="FIRST_COMPLETED")
        except TimeoutError:
            return []
        except FuturesCancelledError as err:  # every task at once: the scheduler is gone
            reasons = ", ".join(sorted({g.reason for g in err.error_groups}))
            raise self._lost(reasons) from err
        out = []
        for fut in done:
            task_id = self._futures.pop(fut)
            try:
                if fut.status == "finished":
                    value = fut.result()
                else:
                    value = fut.exception() or RuntimeError(f"dask task {fut.status}")
            except OSError as err:  # the result could not be fetched (CommClosedError)
                raise self._lost(type(err).__name__) from err
            except cf.CancelledError as err:
                if self.client.status != "running":
                    raise self._lost(f"client {self.client.status}") from err
                value = err
            out.append((task_id, value))
            fut.release()
        return out

    def _lost(self, reason: str) -> EnvironmentFault:
        """The one-line fault of a lost scheduler. The client's own reconnection tracebacks
        (logged while it is closed) are silenced: this line says it all."""
        import logging

        for name in ["distributed", *logging.root.manager.loggerDict]:
            if name.startswith("distributed"):
                logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        return EnvironmentFault(
            f"launcher.address={self.address}: lost the Dask scheduler mid-sweep ({reason}); "
            "finished trials are recorded: start the scheduler again, then run the same "
            "command to resume")

    def close(self) -> None:
        self.client.close()


def make_pool(backend: str, n_jobs: int = -1, address: str = "") -> Pool:
    """The pool for ``launcher.backend`` (raises ConfigError naming the key)."""
    if backend == "serial":
        return SerialPool()
    if backend == "loky":
        return LokyPool(n_jobs)
    if backend == "dask":
        return DaskPool(address)
    raise ConfigError(f"launcher.backend={backend!r} is out of range: allowed "
                      + " | ".join(BACKENDS))
