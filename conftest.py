"""Hypothesis profiles for the whole suite (picked by ``HYPOTHESIS_PROFILE``, default ``dev``).

- ``dev``: random examples, no per-example deadline. Timing belongs to ``bench/``: on a shared,
  noisy machine a 200 ms deadline fails examples that are merely slow (or flaky on re-run).
- ``ci`` (set by ``.ci/run``): the same without randomness (``derandomize``), so a landing is
  judged on the same examples every time; new examples are explored by every ``scripts/test``
  run on a developer's machine, where a failure prints its reproduction blob.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("dev", deadline=None, print_blob=True)
settings.register_profile("ci", deadline=None, print_blob=True, derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))

pytest_plugins = ["pytester"]  # tests/test_processes.py runs sessions of its own
