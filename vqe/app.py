"""``python -m vqe``: the Hydra app. One configuration (all its trials), or a sweep with ``-m``.

    python -m vqe store=vqe store.n=20 env=model1 trials=3
    python -m vqe -m experiment=ch5_m2_rotation               # the whole thesis sweep
    python -m vqe -m experiment=ch5_m2_rotation budget=quick  # its reduced budget and grid
    python -m vqe -m experiment=ch5_m1_noise store.n=10,20 launcher.backend=dask \\
        launcher.address=tcp://HOST:8786

``vqe`` (the console script) is the same. ``+experiment=<id>`` is taken as ``experiment=<id>``.
Both modes go through the same driver (vqe.sweep) and write the same records under
``results_dir``. Errors a user can cause (an unknown key or experiment, a wrong type, a value out
of range) are reported before anything is written, as one line on stderr naming the key, with
exit status 2. Failed trials give exit status 1 after a summary. A machine that cannot be used
(results_dir not a writable folder, a full disk, no Dask scheduler or tracking server at the
given address, an unusable MLflow store) is one line saying what to fix, exit status 3. Ctrl-C
exits 130, SIGTERM (what SLURM sends) 143; both keep every finished trial and mark the MLflow
parent run KILLED.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import sys
import threading
from pathlib import Path

from hydra.core.config_store import ConfigStore
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from vqe.config import ConfigError, RunConfig

# The configs ship inside the package (vqe/conf; the checkout's top-level conf/ is a symlink to
# it), so an installed vqe finds them wherever it is installed.
CONF_DIR = str(Path(__file__).resolve().parent / "conf")
EXIT_FAILED = 1  # some trials failed (recorded as such); the rest of the sweep ran
EXIT_CONFIG = 2  # the configuration is wrong; nothing ran, nothing was written
EXIT_ENVIRONMENT = 3  # the machine, filesystem, scheduler or tracking server is not usable
EXIT_INTERRUPTED = 130  # Ctrl-C
EXIT_TERMINATED = 143  # SIGTERM (128 + 15, what a shell reports for a process it ended)
RESUME = "finished trials are recorded: run the same command to resume"


def register() -> None:
    """Put the typed schema in Hydra's ConfigStore as ``schema`` (conf/config.yaml's defaults)."""
    ConfigStore.instance().store(name="schema", node=RunConfig)


class InvalidConfig(BaseException):  # noqa: N818 - BaseException: Hydra swallows Exception
    """Raised from a Hydra callback, where an ``Exception`` would only become a warning."""

    def __init__(self, err: BaseException) -> None:
        super().__init__(str(err))
        self.err = err


class Terminated(KeyboardInterrupt):
    """SIGTERM, taken like Ctrl-C: the driver's cleanup runs (vqe.sweep.driver.run_sweep)."""


def _on_sigterm(signum, frame) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second one must not cut the cleanup short
    raise Terminated()


class ValidateCallback(Callback):
    """Range checks (vqe.validation.validate) on the composed config before Hydra writes anything.
    In a sweep, every point is checked again by the launcher before the first trial runs."""

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        self._check(config, single=True)

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        self._check(config, single=False)

    @staticmethod
    def _check(config: DictConfig, single: bool) -> None:
        """Ranges; and for a single run, the refusal of an override its point does not read
        (a sweep's points are checked together by the launcher, vqe.sweep.compose)."""
        from vqe.sweep.backends import dask_client_class
        from vqe.sweep.compose import to_run_config
        from vqe.sweep.preflight import EnvironmentFault, UnusableEnvironment, check_results_dir

        try:
            cfg = to_run_config(config)
            if single:
                _refuse_unread_override(cfg, config)
        except _config_errors() as err:
            raise InvalidConfig(err) from err
        try:  # before Hydra makes its folder under results_dir (writes nothing itself)
            check_results_dir(cfg.results_dir, create=False)
            if cfg.launcher.backend == "dask":
                dask_client_class()  # installed? ("pip install 'vqe[dask]'" if not)
        except EnvironmentFault as err:
            raise UnusableEnvironment(err) from err


def _refuse_unread_override(cfg: RunConfig, config: DictConfig) -> None:
    from vqe.sweep.compose import refuse_unread
    from vqe.sweep.points import Point

    overrides = tuple(config.hydra.overrides.task)
    trial_fn = config.hydra.launcher.get("trial_fn", None)
    refuse_unread([Point(cfg, overrides, trial_fn)], [overrides])


def task(cfg: DictConfig) -> float | None:
    """Hydra's task function for a single run: the one point through the sweep driver. Returns
    the point's objective (vqe.sweep.hydra_launch.objective), for a sweeper that optimizes it
    with a launcher that runs one job at a time (Hydra's basic launcher, submitit)."""
    from hydra.core.hydra_config import HydraConfig

    from vqe.sweep.compose import to_run_config
    from vqe.sweep.driver import SweepFailed, run_sweep
    from vqe.sweep.hydra_launch import objective, report
    from vqe.sweep.points import Point
    from vqe.sweep.preflight import UnusableEnvironment
    from vqe.sweep.work import DEFAULT_TRIAL_FN

    hc = HydraConfig.get()
    overrides = tuple(hc.overrides.task)
    trial_fn = hc.launcher.get("trial_fn", DEFAULT_TRIAL_FN)
    point = Point(to_run_config(cfg, overrides), overrides, trial_fn)
    try:
        summary = run_sweep([point], trial_fn=trial_fn)
    except OSError as err:  # EnvironmentFault included; Hydra would add a line of its own
        raise UnusableEnvironment(err) from err
    report(summary)
    if not summary.success:
        raise SweepFailed(summary)
    return objective(point)


def _allowed_keys(err) -> str:
    cls = getattr(err, "object_type", None)
    if cls is not None and dataclasses.is_dataclass(cls):
        return ": allowed keys are " + ", ".join(f.name for f in dataclasses.fields(cls))
    return ""


def error_line(err: BaseException) -> str:
    """One line naming the key (or group) at fault and what is allowed."""
    from hydra.errors import MissingConfigException, OverrideParseException
    from omegaconf.errors import (
        ConfigAttributeError,
        ConfigKeyError,
        OmegaConfBaseException,
        ValidationError,
    )

    if isinstance(err, ConfigError):
        return str(err)
    if isinstance(err.__cause__, ConfigError):  # raised in a plugin Hydra instantiated
        return str(err.__cause__)
    if isinstance(err, MissingConfigException):
        missing = err.missing_cfg_file or ""
        group, _, name = missing.rpartition("/")
        if err.options and group:
            return f"unknown {group} {name!r}: available " + ", ".join(sorted(err.options))
        return str(err).strip().splitlines()[0]
    if isinstance(err, OverrideParseException):
        return str(err).strip().splitlines()[0]
    cause = err if isinstance(err, OmegaConfBaseException) else err.__cause__
    if isinstance(cause, OmegaConfBaseException):
        key = cause.full_key or "?"
        msg = str(getattr(cause, "msg", cause)).strip().splitlines()[0]
        if isinstance(cause, ConfigKeyError | ConfigAttributeError):
            return f"unknown key {key!r}{_allowed_keys(cause)}"
        if isinstance(cause, ValidationError):
            return f"{key}: {msg}"
        return f"{key}: {msg}"
    text = [t.strip() for t in str(err).strip().splitlines() if t.strip()]
    if len(text) >= 2 and text[0].endswith("composing config:"):  # OmegaConf's cause, inlined
        where = text[0].split(":", 1)[0]
        return f"{where}: {text[1]}"
    return text[0] if text else type(err).__name__


def experiment_overrides(args: list[str]) -> list[str]:
    """``+experiment=<id>`` as ``experiment=<id>``: the experiment group has a default (none,
    conf/config.yaml), which Hydra selects with ``experiment=<id>`` and refuses to append to;
    both spellings are in use (Hydra's documentation writes ``+experiment``)."""
    return [a.removeprefix("+") if a.startswith("+experiment=") else a for a in args]


def _config_errors() -> tuple[type[BaseException], ...]:
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    return (ConfigError, HydraException, OmegaConfBaseException)


def main(argv: list[str] | None = None) -> int:
    """Run the app on ``argv`` (default: the command line); return the exit status."""
    import hydra

    from vqe.sweep.driver import SweepFailed
    from vqe.sweep.preflight import UnusableEnvironment

    os.environ["HYDRA_FULL_ERROR"] = "1"  # let errors reach the one-line edge below
    register()
    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    sys.argv = [sys.argv[0], *experiment_overrides(sys.argv[1:])]
    entry = hydra.main(config_path=CONF_DIR, config_name="config", version_base="1.3")(task)
    in_main = threading.current_thread() is threading.main_thread()  # signals: main only
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if in_main else None
    try:
        entry()
    except SweepFailed as err:
        return _failed_exit(err.summary)
    except Terminated:
        print(f"vqe: terminated (SIGTERM); {RESUME}", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"vqe: interrupted; {RESUME}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except UnusableEnvironment as err:
        return _environment_exit(err.err)
    except InvalidConfig as err:
        print(f"vqe: error: {error_line(err.err)}", file=sys.stderr)
        return EXIT_CONFIG
    except _config_errors() as err:
        print(f"vqe: error: {error_line(err)}", file=sys.stderr)
        return EXIT_CONFIG
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)
    return 0


def _environment_exit(err: OSError) -> int:
    """One line on what to fix (vqe.sweep.preflight), status 3: an EnvironmentFault says it
    itself; any other OSError is the filesystem failing mid-sweep (a full disk, ...)."""
    from vqe.sweep.preflight import EnvironmentFault, describe

    line = str(err) if isinstance(err, EnvironmentFault) else f"{describe(err)}; {RESUME}"
    print(f"vqe: error: {line}", file=sys.stderr)
    return EXIT_ENVIRONMENT


def _failed_exit(summary) -> int:
    """Status 1 if trials failed; 3 if every trial ran but MLflow could not be used."""
    if summary.failed:
        print(f"vqe: {summary.failed} trials failed, {len(summary.tracking_errors)} MLflow "
              "errors (summary above)", file=sys.stderr)
        return EXIT_FAILED
    print(f"vqe: every trial is recorded, but MLflow failed ({len(summary.tracking_errors)} "
          "errors, above)", file=sys.stderr)
    return EXIT_ENVIRONMENT
