"""What a worker process runs: one trial, turned into an :class:`Outcome` (never an exception).

Workers only compute and return data; they never open record files or the MLflow store.
"""

from __future__ import annotations

import importlib
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

from vqe.config import ConfigError, RunConfig
from vqe.records.schema import STATUS_FAILED, STATUS_OK, STATUS_REFUSED
from vqe.result import TrialResult

TrialFn = Callable[[RunConfig, int], TrialResult]
DEFAULT_TRIAL_FN = "vqe.trial:run_trial"
MESSAGE_CHARS = 500  # longest error message kept in a record


@dataclass
class Outcome:
    """One trial's result as the driver receives it. ``seconds``: wall time of the call;
    ``cpu_seconds``: CPU time of the worker process during the call (unaffected by other
    processes competing for the cores)."""

    status: str  # STATUS_OK | STATUS_REFUSED | STATUS_FAILED
    result: TrialResult | None
    message: str
    seconds: float
    cpu_seconds: float = 0.0


def resolve(path: str | TrialFn) -> TrialFn:
    """A trial function from ``"module:function"`` (or the callable itself)."""
    if callable(path):
        return path
    module, _, name = str(path).partition(":")
    if not module or not name:
        raise ConfigError(f"hydra.launcher.trial_fn={path!r}: expected module:function")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as err:
        raise ConfigError(f"hydra.launcher.trial_fn={path!r}: cannot import ({err})") from err
    if not callable(fn):
        raise ConfigError(f"hydra.launcher.trial_fn={path!r}: not callable")
    return fn


def is_refusal(err: BaseException) -> bool:
    """True for a value store's refusal to allocate (vqe.stores.lattice.MemoryBudgetError)."""
    return isinstance(err, ConfigError) and hasattr(err, "needed_bytes")


def one_line(err: BaseException) -> str:
    """``Type: first line of the message (at file:line)``, at most MESSAGE_CHARS characters."""
    text = str(err).strip().splitlines()
    msg = f"{type(err).__name__}: {text[0] if text else ''}".rstrip(": ")
    frames = traceback.extract_tb(err.__traceback__)
    if frames:
        last = frames[-1]
        msg += f" (at {last.filename.rsplit('/', 1)[-1]}:{last.lineno})"
    return msg[:MESSAGE_CHARS]


def execute(trial_fn: str | TrialFn, cfg: RunConfig, trial: int) -> Outcome:
    """Run ``trial_fn(cfg, trial)`` and classify the outcome: ok, refused or failed."""
    start, cpu = time.perf_counter(), time.process_time()
    try:
        result = resolve(trial_fn)(cfg, trial)
    except Exception as err:  # noqa: BLE001 - any error of a trial is a recorded outcome
        status = STATUS_REFUSED if is_refusal(err) else STATUS_FAILED
        return Outcome(status, None, one_line(err), time.perf_counter() - start,
                       time.process_time() - cpu)
    return Outcome(STATUS_OK, result, "", time.perf_counter() - start, time.process_time() - cpu)
