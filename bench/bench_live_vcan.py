"""Real-time runs against ``rigdaq emulate`` on SocketCAN vcan0 under load (run it in the VM).

    VCAN_CACHE=/work/.vcan-cache flock /work/vm.lock scripts/vcan-run \\
        .venv/bin/python bench/bench_live_vcan.py [--runs 3]

``rigdaq emulate`` in one process and ``rigdaq run SEQ --rig RIG --interface socketcan --channel
vcan0`` (no ``--virtual``: the hardware path) in others, one after the other, beside two busy
processes per core and a disk writer that fsyncs. The VM emulates its CPU 50-75 times slower
than the host, so the rig runs at 10 Hz with its watchdogs 40 times the real ones (heartbeat
2 s, counter 4 s), as tests/socketcan/test_contract_vcan.py does. Reported: the emulated
actuator's trips, and from each run's recording (``/can/rig/tx``, the sender's send stamps) the
largest setpoint gap and the jitter p99 |gap - T|. The baseline is a first run without the load.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml
from _common import RIG, start_load

from rigdaq.canmodel.frames import Frames
from rigdaq.record.mcap_reader import McapRunReader

RATE = 10.0
SCALE = 40.0
STEPS = [
    {"tare": {"duration": "2 s"}},
    {"ramp": {"position": "-10 mm", "duration": "4 s"}},
    {"ramp": {"position": "0 mm", "duration": "4 s"}},
]


def rig_file(tmp: Path, interface: str, channel: str) -> Path:
    """The spring-only rig at RATE on vcan0, its simulated watchdogs SCALE times the real."""
    d = yaml.safe_load(RIG.read_text())
    here = RIG.parent
    sim = yaml.safe_load((here / d["simulation"]).read_text())
    sim["actuator"]["heartbeat_timeout"] = f"{50 * SCALE:g} ms"
    sim["actuator"]["counter_timeout"] = f"{100 * SCALE:g} ms"
    (tmp / "sim.yaml").write_text(yaml.safe_dump(sim, sort_keys=False))
    d["simulation"] = str(tmp / "sim.yaml")
    d["calibration_dir"] = str((here / d["calibration_dir"]).resolve())
    d["can"]["sample_rate"] = d["can"]["setpoint"]["rate"] = f"{RATE:g} Hz"
    for bus in d["can"]["buses"].values():
        bus.update(interface=interface, channel=channel, dbc=str((here / bus["dbc"]).resolve()))
    p = tmp / "rig.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p


def rigdaq(*argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "rigdaq.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def one_run(rig: Path, seq: Path, out: Path) -> tuple[str, np.ndarray]:
    """``rigdaq run`` on vcan0; its status line and the send times [s] it recorded."""
    text = rigdaq("run", str(seq), "--rig", str(rig), "--out", str(out), "--force").communicate(
        timeout=1200
    )[0]
    if not out.is_dir():
        raise RuntimeError(f"rigdaq run recorded nothing:\n{text[-2000:]}")
    runs = sorted(p for p in out.iterdir() if p.is_dir())
    reader = McapRunReader(runs[-1] / "run.mcap")
    tx = Frames.concatenate(f.frames for f in reader.frame_runs(("tx",)))
    status = next((ln for ln in text.splitlines() if ln.startswith("run ")), text[-300:])
    return status, np.sort(tx.t_ns) * 1e-9


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--interface", default="socketcan")
    ap.add_argument("--channel", default="vcan0")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="rigdaq-vcan-bench-"))
    rig = rig_file(tmp, a.interface, a.channel)
    seq = tmp / "seq.yaml"
    seq.write_text(yaml.safe_dump({"rigdaq": "sequence/1", "name": "vcan", "steps": STEPS}))
    emulator = rigdaq("emulate", str(rig))
    if emulator.stdout is None:
        raise RuntimeError("no pipe from rigdaq emulate")
    print(emulator.stdout.readline().rstrip(), flush=True)  # its bus is open
    load: list[mp.Process] = []
    results = []
    try:
        for i in range(a.runs + 1):
            if i == 1:
                load = start_load(str(tmp / "w"))
            status, t = one_run(rig, seq, tmp / f"rec{i}")
            gaps = np.diff(t)
            results.append((i > 0, status, gaps))
            print(
                f"{'loaded' if i else 'quiet':6} {status}; {t.size} setpoints, largest gap "
                f"{gaps.max() * 1e3:.1f} ms, jitter p99 "
                f"{np.percentile(np.abs(gaps - 1 / RATE), 99) * 1e3:.2f} ms",
                flush=True,
            )
    finally:
        for p in load:
            p.kill()
        emulator.send_signal(signal.SIGTERM)
        rest = emulator.communicate(timeout=120)[0]
    trips = [ln for ln in rest.splitlines() if "actuator tripped" in ln]
    loaded = np.concatenate([g for is_loaded, _, g in results if is_loaded])
    quiet = np.concatenate([g for is_loaded, _, g in results if not is_loaded])
    print(rest.strip().splitlines()[-1] if rest.strip() else "emulator said nothing")
    print(
        f"{a.interface} {a.channel} at {RATE:g} Hz beside {len(load) - 1} busy processes + 1 "
        f"fsync writer: "
        f"{len(trips)} trips over {a.runs} runs; largest gap {loaded.max() * 1e3:.1f} ms "
        f"(period {1e3 / RATE:.0f} ms), jitter p99 "
        f"{np.percentile(np.abs(loaded - 1 / RATE), 99) * 1e3:.2f} ms; quiet: largest "
        f"{quiet.max() * 1e3:.1f} ms, p99 {np.percentile(np.abs(quiet - 1 / RATE), 99) * 1e3:.2f}"
        f" ms; largest gap loaded / quiet {loaded.max() / quiet.max():.2f}x"
    )


if __name__ == "__main__":
    main()
