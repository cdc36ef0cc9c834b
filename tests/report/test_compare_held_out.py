"""``rigdaq compare`` on a run with two signal steps: held-out validation as Kat (2012) did."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigdaq.report.comparison import compare_run, comparison_markdown

from ..virtual_run import record_virtual_run

SEQUENCE = """\
rigdaq: sequence/1
name: two-signals
steps:
  - tare: {duration: 1 s}
  - signal: {name: 1m-short}
  - signal: {name: sine-0.5}
"""


@pytest.fixture(scope="module")
def two_signal_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("two-signals")
    return record_virtual_run(base, SEQUENCE, "rigdaq-test-held-out")


def test_networks_and_epls_scored_on_the_held_out_signal(two_signal_run: Path) -> None:
    c = compare_run(two_signal_run, train_samples=1500, train_iterations=60, repeats=1)
    assert {(t, v) for t, v, _ in c.held_out} == {("2 signal 1m-short", "5 signal sine-0.5")}
    held = {s.name: s for _, _, s in c.held_out}
    assert set(held) == {s.name for s in c.scores}
    own = {s.name: s for s in c.scores}
    # the thesis's velocity network does far worse on a signal it was not trained on
    assert held["nn-velocity"].rms > 1.5 * own["nn-velocity"].rms
    # the EPLS of the virtual spring's own formulation predicts the held-out sine to the noise
    assert held["elastic-nonlinear"].rms < 40.0
    text = comparison_markdown(c)
    assert "## Validated on held-out signals" in text
    assert "| nn-velocity | 2 signal 1m-short | 5 signal sine-0.5 |" in text


def test_one_step_has_no_held_out_validation(two_signal_run: Path) -> None:
    c = compare_run(two_signal_run, step=2, train_samples=1500, train_iterations=30, repeats=1)
    assert c.held_out == ()
    assert "no held-out validation" in comparison_markdown(c)
