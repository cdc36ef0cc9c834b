"""Foxglove live: the WebSocket server's channels, read by a WebSocket client on 127.0.0.1, from
the publisher itself and from ``rigdaq monitor --virtual --foxglove`` and ``rigdaq run``."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rigdaq.bus.pipeline import converter_for
from rigdaq.bus.samples import SampleDecoder
from rigdaq.config import load_rig
from rigdaq.config.sequence import load_sequence
from rigdaq.interchange.foxglove_live import LOAD_NAMES, FoxgloveLive, FoxgloveRun
from rigdaq.record.mcap_reader import read_events
from rigdaq.record.synthetic import SyntheticFrames
from rigdaq.sequence.runner import Runner
from rigdaq.sim.drivers import SteppedDriver

from .foxglove_client import collect

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "rigs" / "multileaf-spring-only.yaml"
LAYOUT = ROOT / "rigs" / "foxglove" / "rigdaq-layout.json"


@pytest.fixture(scope="module")
def rig():
    return load_rig(RIG)


def test_published_samples_loads_limits_and_events_arrive(rig):
    dec = SampleDecoder(rig.can)
    rx = next(iter(SyntheticFrames(rig.can).blocks(500, 500)))[0]
    samples = dec.process({"rig": rx})
    conv = converter_for(rig).convert(samples)
    t_ns = 1_765_674_123_000_000_000 + np.arange(len(conv), dtype=np.int64) * 2_000_000  # 500 Hz
    live = FoxgloveLive(rig.cells, [lc.name for lc in rig.loadcells], port=0, rate=50.0)
    sent: dict[str, int] = {}

    def publish() -> None:
        sent["samples"] = live.publish(conv, t_ns)
        live.limits("hold", "tracking error 6 mm", "signal 1m-short", 12.5)
        live.link({"frames_lost": 3, "samples_lost": 1, "buses": {"rig": {"error_frames": 2}}})
        live.event({"t_ns": int(t_ns[0]), "kind": "tare", "message": "cells zeroed", "data": {}})

    try:
        got, channels = collect(f"ws://127.0.0.1:{live.port}", 2.0, publish)
    finally:
        live.close()
    assert set(channels) == {
        "/rigdaq/channels", "/rigdaq/loads/front", "/rigdaq/loads/rear", "/rigdaq/limits",
        "/rigdaq/link", "/rigdaq/events",
    }  # fmt: skip
    assert all(c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema" for c in
               channels.values())  # fmt: skip
    rows = got["/rigdaq/channels"]
    # 500 samples at 500 Hz is 1 s: 50 published at 50 Hz, each the first of its 20 ms tick
    assert len(rows) == sent["samples"] == 50
    picked = np.arange(0, len(conv), 10)[: len(rows)]
    assert [r["log_time"] for r in rows] == t_ns[picked].tolist()
    for k, cell in enumerate(conv.cells):
        np.testing.assert_allclose([r["cells"][cell] for r in rows], conv.force[picked, k])
    np.testing.assert_allclose([r["displacement"] for r in rows], conv.displacement[picked])
    front = got["/rigdaq/loads/front"]
    np.testing.assert_allclose(
        [[r[k] for k in LOAD_NAMES] for r in front], conv.loads["front"][picked]
    )
    (limits,) = got["/rigdaq/limits"]
    assert limits["action"] == "hold" and limits["reason"] == "tracking error 6 mm"
    (link,) = got["/rigdaq/link"]
    assert link["frames_lost"] == 3 and link["error_frames"] == 2
    assert got["/rigdaq/events"][0]["kind"] == "tare"


def _url(proc: subprocess.Popen[str]) -> str:
    assert proc.stderr is not None
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        m = re.search(r"Foxglove: open connection (ws://\S+)", line)
        if m:
            return m.group(1)
        if proc.poll() is not None:
            break
    proc.kill()
    pytest.fail(f"no Foxglove URL on stderr: {proc.communicate()}")


def _rigdaq(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "rigdaq", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_monitor_serves_the_virtual_rig_to_foxglove():
    proc = _rigdaq("monitor", str(RIG), "--virtual", "--duration", "8", "--foxglove", "0")
    try:
        got, _ = collect(_url(proc), 3.0)
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0
    assert "summary:" in out
    rows = got["/rigdaq/channels"]
    assert len(rows) > 20  # 50 Hz for 3 s, less the start-up
    assert all(r["cells"]["L1"] is not None for r in rows)
    # a tick's channels and loads go out as two messages: the 3 s window may cut a tick's pair
    # at either end, never in between
    times = {r["log_time"] for r in rows}
    loads = {r["log_time"] for r in got["/rigdaq/loads/front"]}
    both = sorted(times & loads)
    assert len(both) > 20 and len(times ^ loads) <= 2
    assert all(t < both[0] or t > both[-1] for t in times ^ loads)
    assert got["/rigdaq/link"][-1]["samples_lost"] == 0


def test_run_serves_limits_and_events_to_foxglove(tmp_path):
    seq = tmp_path / "seq.yaml"
    seq.write_text(
        "rigdaq: sequence/1\nname: fox\ndescription: tare and a dwell\n"
        "steps:\n  - tare: {duration: 1 s}\n  - dwell: {duration: 40 s}\n"
    )
    proc = _rigdaq(
        "run", str(seq), "--rig", str(RIG), "--virtual", "--out", str(tmp_path / "runs"),
        "--foxglove", "0",
    )  # fmt: skip
    try:
        got, _ = collect(_url(proc), 3.0)
        out, err = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "success" in out
    assert got["/rigdaq/channels"] and got["/rigdaq/loads/rear"]
    assert {r["action"] for r in got["/rigdaq/limits"]} <= {"none", "indicate"}
    assert any(r["step"].startswith(("tare", "dwell")) for r in got["/rigdaq/limits"])


def test_a_run_on_foxglove_is_a_subscriber_of_the_runner(rig, tmp_path):
    """FoxgloveRun takes the runner's data and documents like any subscriber: the run events
    arrive as the recording writes them, the progress as the limit state, each poll's link."""
    seq = tmp_path / "seq.yaml"
    seq.write_text(
        "rigdaq: sequence/1\nname: fox\nsteps:\n  - tare: {duration: 0.5 s}\n"
        "  - ramp: {position: -10 mm, duration: 1 s}\n"
    )
    live = FoxgloveLive(rig.cells, [lc.name for lc in rig.loadcells], port=0)
    done: dict[str, Any] = {}

    def run() -> None:
        driver = SteppedDriver(rig, channel="test-foxglove-run")
        try:
            runner = Runner(rig, load_sequence(seq), driver, root=tmp_path / "rec",
                            subscribers=[FoxgloveRun(live)])  # fmt: skip
            done["result"] = runner.run()
        finally:
            driver.close()

    try:
        got, _ = collect(f"ws://127.0.0.1:{live.port}", 1.0, run)
    finally:
        live.close()
    r = done["result"]
    assert r.status == "success"
    recorded = [e["kind"] for e in read_events(r.run.mcap)]
    assert [e["kind"] for e in got["/rigdaq/events"]] == recorded
    assert recorded[-1] == "stop" and got["/rigdaq/events"][-1]["data"]["exit_status"] == "success"
    limits = got["/rigdaq/limits"]
    assert len(limits) >= 15 and {x["action"] for x in limits} == {"none"}
    assert limits[-1]["step"].startswith("ramp") and limits[-1]["run_time"] == pytest.approx(1.5)
    assert got["/rigdaq/link"] and got["/rigdaq/link"][-1]["samples_lost"] == 0
    assert got["/rigdaq/channels"] and got["/rigdaq/loads/front"]


def test_the_shipped_layout_names_the_published_topics():
    layout = json.loads(LAYOUT.read_text())
    text = json.dumps(layout)
    for topic in ("/rigdaq/channels", "/rigdaq/loads/front", "/rigdaq/loads/rear",
                  "/rigdaq/link", "/rigdaq/limits"):  # fmt: skip
        assert topic in text
    plots = [v for k, v in layout["configById"].items() if k.startswith("Plot!")]
    xy = [p for p in plots if p.get("xAxisVal") == "custom"]
    assert xy, "a force-displacement (x-y) plot"
    assert "/rigdaq/channels.displacement" in json.dumps(xy)
    # every field of /rigdaq/channels a panel plots is one the server publishes
    fields = set(re.findall(r"/rigdaq/channels\.(\w+)", text))
    assert fields and fields <= {"displacement", "actuator_force", "loadcell_spring_force", "cells"}
