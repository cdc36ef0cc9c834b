"""The processes a test starts end with it (tests/processes.py, the ``spawn`` fixture and the
check after every test in tests/conftest.py): a test that fails mid-way with a child running
leaves no ``ResourceWarning`` for the next test to fail on.

Each case is a small session of its own (pytester, in a subprocess, ``filterwarnings = error``
as here, this suite's tests/conftest.py): tests that start ``sleep`` with a pipe and then fail
(a planted failure), each followed by a test that collects garbage, where a leaked ``Popen``
would warn.
"""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
HEAD = """
import gc, subprocess, sys
from processes import start

SLEEP = [sys.executable, "-c", "import time; time.sleep(60)"]
"""
PLANTED = """
def test_planted_failure_{name}({fixture}):
    proc = {start}(SLEEP, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    assert proc.poll() is None
    assert False, "planted failure"

def test_after_{name}():
    gc.collect()
"""
LEAK = """
def test_passes_but_leaves_a_child():
    start(SLEEP, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)

def test_after_the_leak():
    gc.collect()
"""


def _session(pytester: pytest.Pytester, tests: str) -> pytest.RunResult:
    """``tests`` (after :data:`HEAD`) run in a session with this suite's conftest."""
    pytester.makeini("[pytest]\nfilterwarnings = error\n")
    pytester.makepyfile(processes=(HERE / "processes.py").read_text())
    conftest = (HERE / "conftest.py").read_text().replace("from .processes", "from processes")
    pytester.makeconftest(conftest)
    pytester.makepyfile(test_planted=HEAD + tests)
    return pytester.runpytest_subprocess("-p", "no:cacheprovider", "-v")


def test_without_an_end_the_next_test_fails_on_the_leaked_child(pytester):
    """The failure this suite guards against: a raw ``Popen`` that nobody ends."""
    r = _session(pytester, PLANTED.format(name="raw", fixture="", start="subprocess.Popen"))
    r.assert_outcomes(failed=2)
    r.stdout.fnmatch_lines(["*test_after_raw FAILED*"])
    assert "ResourceWarning" in r.stdout.str() and "still running" in r.stdout.str()


def test_failed_tests_end_their_children_and_the_next_tests_pass(pytester):
    r = _session(
        pytester,
        PLANTED.format(name="spawn", fixture="spawn", start="spawn")
        + PLANTED.format(name="start", fixture="", start="start")
        + LEAK,
    )
    r.assert_outcomes(passed=4, failed=2, errors=1)  # the leaking test: passed, then error
    for name in ("spawn", "start"):
        r.stdout.fnmatch_lines([f"*test_planted_failure_{name} FAILED*"])
        r.stdout.fnmatch_lines([f"*test_after_{name} PASSED*"])
    # a test that passed but left its child running fails (in its teardown), not the next one
    r.stdout.fnmatch_lines(["*test_passes_but_leaves_a_child ERROR*"])
    r.stdout.fnmatch_lines(["*the test left processes running (ended now)*time.sleep(60)*"])
    r.stdout.fnmatch_lines(["*test_after_the_leak PASSED*"])
    assert "ResourceWarning" not in r.stdout.str()
