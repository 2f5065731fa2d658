"""Suite-wide guards: a test runs what its id says and leaves shared data as it found it.

- **Shared data stays unchanged.** Before a test is set up, the module-level data of its module
  (case tables, arrays, random generators, dataclass instances) and its parameter values are
  fingerprinted; after its set-up, the fixtures it uses of a wider scope than the function;
  after its teardown all are compared. A change is an error of that test naming what changed:
  a test that mutates what the next case or the next test reads (``CASES[i][3].pop(...)``, an
  in-place edit of a module array, a draw from a module-level generator, a change to a
  module-scoped fixture's value) would otherwise make later cases run something other than
  their ids say.
- **No collapsed parametrisation.** Two cases of one test with the same parameter values fail
  at set-up, naming the case they repeat (pytest would run both under distinct ids).
- **No ignored parameter.** A parametrised argument that the test function never reads fails
  at set-up: its cases would differ in their ids only.

Fingerprints are pickles; a value that cannot be pickled is not checked.
"""

from __future__ import annotations

import dataclasses
import dis
import pickle
import types

import pytest

pytest_plugins = ["pytester"]  # tests/test_suite_guards.py runs small suites through these

_CONTAINERS = (list, tuple, dict, set, frozenset, bytearray, types.MappingProxyType)
_DATA_LIBRARIES = ("numpy", "pandas", "pyarrow")  # arrays, generators, frames, tables
_WIDE_SCOPES = ("session", "package", "module", "class")

_BEFORE = pytest.StashKey[dict]()
_REPEATS = pytest.StashKey[dict]()


def _is_data(value) -> bool:
    """Mutable data a test could change for the next one: containers, dataclass instances and
    numpy / pandas / pyarrow objects (not scalars, paths, modules, functions, clusters...)."""
    if isinstance(value, _CONTAINERS):
        return True
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return True
    return type(value).__module__.split(".")[0] in _DATA_LIBRARIES


def _fingerprint(value) -> bytes | None:
    try:
        return pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # not picklable: not checked
        return None


def _module_data(item) -> dict[str, object]:
    module = getattr(item, "module", None)
    if module is None:
        return {}
    return {f"module global {name}": value for name, value in vars(module).items()
            if not name.startswith("__") and _is_data(value)}


def _params(item) -> dict[str, object]:
    callspec = getattr(item, "callspec", None)
    if callspec is None:
        return {}
    return {f"parameter {name}": value for name, value in callspec.params.items()
            if _is_data(value)}


def _wide_fixtures(item) -> dict[str, object]:
    info = getattr(item, "_fixtureinfo", None)
    funcargs = getattr(item, "funcargs", None) or {}
    out = {}
    for name, defs in (info.name2fixturedefs.items() if info is not None else ()):
        if (defs and defs[-1].scope in _WIDE_SCOPES and name in funcargs
                and _is_data(funcargs[name])):
            out[f"{defs[-1].scope}-scoped fixture {name}"] = funcargs[name]
    return out


def _prints(values: dict[str, object]) -> dict[str, bytes]:
    return {k: fp for k, v in values.items() if (fp := _fingerprint(v)) is not None}


def _reads(code: types.CodeType, name: str) -> bool:
    """Whether a function's code reads its argument ``name`` (directly or from a closure)."""
    if name in code.co_cellvars:
        return True
    for ins in dis.get_instructions(code):
        if ins.opname.startswith("LOAD") and (
                ins.argval == name or (isinstance(ins.argval, tuple) and name in ins.argval)):
            return True
    return False


def pytest_collection_modifyitems(config, items):
    """Find repeated parameter sets and ignored parameters (reported at each case's set-up)."""
    problems: dict[str, str] = {}
    seen: dict[tuple[str, bytes], str] = {}
    for item in items:
        callspec = getattr(item, "callspec", None)
        function = getattr(item, "function", None)
        if callspec is None or function is None:
            continue
        code = getattr(function, "__code__", None)
        args = code.co_varnames[: code.co_argcount + code.co_kwonlyargcount] if code else ()
        ignored = [n for n in callspec.params if n in args and not _reads(code, n)]
        if ignored:
            problems[item.nodeid] = (f"ignored parameter: {', '.join(ignored)} never read by the "
                                     "test, so its cases differ in their ids only")
            continue
        key = _fingerprint(sorted(callspec.params.items()))
        if key is None:
            continue
        test = item.nodeid.split("[", 1)[0]
        first = seen.setdefault((test, key), item.nodeid)
        if first != item.nodeid:
            problems[item.nodeid] = (f"collapsed parametrisation: the same parameters as "
                                     f"{first}")
    config.stash[_REPEATS] = problems


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_setup(item):
    before = _prints({**_module_data(item), **_params(item)})
    item.stash[_BEFORE] = before
    result = yield
    before.update(_prints(_wide_fixtures(item)))
    problem = item.config.stash.get(_REPEATS, {}).get(item.nodeid)
    if problem:
        pytest.fail(problem, pytrace=False)
    return result


@pytest.hookimpl(wrapper=True, trylast=True)
def pytest_runtest_teardown(item, nextitem):
    result = yield
    before = item.stash.get(_BEFORE, None)
    if before:
        now = {**_module_data(item), **_params(item), **_wide_fixtures(item)}
        changed = [k for k, fp in before.items() if k in now and _fingerprint(now[k]) != fp]
        if changed:
            pytest.fail(f"the test changed shared data: {', '.join(changed)} (later cases "
                        "and tests would read the changed value)", pytrace=False)
    return result
