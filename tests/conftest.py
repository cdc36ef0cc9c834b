"""Fixtures of the whole test suite: processes a test starts end with the test (tests/processes.py).

A failed test's traceback keeps its locals alive until the next test runs; a child process or an
open pipe among them would fail that next test with a ``ResourceWarning``. So:

- ``spawn`` starts a process that is ended when the test ends, passed or failed;
- after every test, whatever was started through tests/processes.py and is still running is
  ended; a test that passed but left one fails in its teardown (it would leak when it fails).
"""

from __future__ import annotations

import subprocess
from collections.abc import Callable, Generator, Iterator, Sequence
from typing import Any

import pytest

from .processes import end, left_running, start


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    """Note on the item whether its call phase failed (for :func:`_processes_end_with_the_test`)."""
    report = yield
    if report.when == "call":
        item.stash[_CALL_FAILED] = report.failed
    return report


_CALL_FAILED = pytest.StashKey[bool]()


@pytest.fixture(autouse=True)
def _processes_end_with_the_test(request: pytest.FixtureRequest) -> Iterator[None]:
    """End every process the test started and left running; fail a passed test that left one."""
    yield
    left = left_running()
    if left and not request.node.stash.get(_CALL_FAILED, True):
        pytest.fail(f"the test left processes running (ended now): {left}", pytrace=False)


@pytest.fixture
def spawn(request: pytest.FixtureRequest) -> Callable[..., subprocess.Popen[Any]]:
    """``spawn(argv, **popen)``: ``subprocess.Popen``, ended (SIGTERM, then SIGKILL; reaped,
    pipes closed) when the test ends, whatever its outcome."""

    def spawn(argv: Sequence[str], grace: float = 10.0, **popen: Any) -> subprocess.Popen[Any]:
        proc = start(argv, **popen)
        request.addfinalizer(lambda: end(proc, grace))
        return proc

    return spawn
