"""The suite's guards (tests/conftest.py) catch each pattern they are for, in a small suite run
through pytester with the same conftest, and leave honest tests alone."""

from __future__ import annotations

from pathlib import Path

import pytest

CONFTEST = (Path(__file__).with_name("conftest.py")).read_text()


@pytest.fixture
def suite(pytester):
    pytester.makeconftest(CONFTEST)

    def run(source: str):
        pytester.makepyfile(test_case=source)
        return pytester.runpytest_inprocess("-q", "-p", "no:cacheprovider")

    return run


def test_popping_from_a_shared_case_table_is_an_error(suite):
    result = suite('''
import pytest
CASES = [("a", {"n": 6}), ("b", {})]

@pytest.mark.parametrize("policy", ["x", "y"])
@pytest.mark.parametrize("name, kw", CASES)
def test_case(name, kw, policy):
    assert kw.pop("n", 4) in (4, 6) and name + policy
''')
    result.assert_outcomes(passed=4, errors=1)  # the case that popped; the next ran with 4
    result.stdout.fnmatch_lines(["*the test changed shared data: module global CASES*"])


def test_changing_a_parameter_shared_by_stacked_cases_is_an_error(suite):
    result = suite('''
import pytest

@pytest.mark.parametrize("policy", ["x", "y"])
@pytest.mark.parametrize("kw", [{"n": 6}])
def test_case(kw, policy):
    kw.setdefault("seen", policy)
''')
    result.assert_outcomes(passed=2, errors=1)
    result.stdout.fnmatch_lines(["*shared data: parameter kw*"])


def test_mutating_a_module_scoped_fixture_or_array_or_generator_is_an_error(suite):
    result = suite('''
import numpy as np
import pytest

BASE = np.arange(4.0)
RNG = np.random.default_rng(0)

@pytest.fixture(scope="module")
def table():
    return {"rows": [1, 2]}

def test_fixture(table):
    table["rows"].append(3)

def test_array():
    BASE[0] = 9.0

def test_generator():
    RNG.random()

def test_reads_only(table):
    assert table["rows"][:2] == [1, 2] and BASE.sum() > 0
''')
    result.assert_outcomes(passed=4, errors=3)
    result.stdout.fnmatch_lines_random(["*module-scoped fixture table*",
                                        "*module global BASE*", "*module global RNG*"])


def test_a_monkeypatched_global_restored_at_teardown_is_fine(suite):
    result = suite('''
import test_case
LIMITS = {"n": 1}

def test_patch(monkeypatch):
    monkeypatch.setitem(LIMITS, "n", 3)
    monkeypatch.setattr(test_case, "LIMITS", {"n": 2})
    assert test_case.LIMITS == {"n": 2}
''')
    result.assert_outcomes(passed=1)


def test_a_collapsed_parametrisation_fails_naming_its_twin(suite):
    result = suite('''
import pytest
A = {"n": 4}

@pytest.mark.parametrize("kw, k", [(A, 1), ({"n": 4}, 1), ({"n": 6}, 1)],
                         ids=["four", "also4", "six"])
def test_case(kw, k):
    assert kw["n"] * k > 0
''')
    result.assert_outcomes(passed=2, errors=1)
    result.stdout.fnmatch_lines(["*ERROR at setup of test_case[[]also4[]]*",
                                 "collapsed parametrisation: the same parameters as "
                                 "test_case.py::test_case[[]four[]]"])


def test_a_parameter_the_test_never_reads_fails(suite):
    result = suite('''
import pytest

@pytest.mark.parametrize("policy", ["x", "y"])
@pytest.mark.parametrize("n", [1, 2])
def test_case(n, policy):
    assert n > 0

@pytest.mark.parametrize("n", [1, 2])
def test_in_a_closure(n):
    assert all(k < n + 1 for k in range(n))
''')
    result.assert_outcomes(passed=2, errors=4)
    result.stdout.fnmatch_lines(["ignored parameter: policy never read by the test*"])
