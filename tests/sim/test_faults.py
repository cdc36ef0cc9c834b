"""Every injected fault is seen by the acquisition's link health exactly as injected."""

from __future__ import annotations

import time

import pytest

from rigdaq.sim.faults import (
    BusOff,
    CorruptDlc,
    DropFrames,
    ErrorBurst,
    FaultInjector,
    RandomDrops,
    Stall,
    UnknownIds,
)
from rigdaq.sim.loopback import SimLoop

N = 600
MEMBERS = (
    "ACTUATOR_FB",
    "BRIDGE_F1",
    "BRIDGE_F2",
    "BRIDGE_F3",
    "BRIDGE_R1",
    "BRIDGE_R2",
    "BRIDGE_R3",
)

CASES = {
    "drop": [DropFrames("BRIDGE_F2", start=100, count=3), DropFrames("ACTUATOR_FB", 400)],
    "random-drops": [RandomDrops(0.02, start=10, samples=500)],
    "bad-dlc": [CorruptDlc("BRIDGE_R1", sample=50), CorruptDlc("BRIDGE_F3", 51, length=0)],
    "unknown-ids": [UnknownIds(sample=70, arbitration_id=0x7E0, count=4), UnknownIds(71, 0x123)],
    "error-burst": [ErrorBurst(sample=80, count=7)],
    "stall": [Stall(start=200, samples=30)],
    "bus-off": [BusOff(sample=300)],
    "bus-off-silent": [BusOff(sample=300, silent=12)],
    "all": [
        DropFrames("BRIDGE_R3", 20, 2),
        CorruptDlc("ACTUATOR_FB", 40),
        UnknownIds(60),
        ErrorBurst(90, 3),
        Stall(150, 5),
        BusOff(300, silent=4),
    ],
}


def wait_for(predicate, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError("condition not reached")
        time.sleep(0.005)


def run(loop: SimLoop, faults) -> None:
    """Step N samples; after a bus-off, wait for the acquisition to reopen before going on
    (a real controller is off the bus meanwhile: the fault's ``silent`` samples)."""
    h = loop.acquisition.health.bus(loop.bus_name)
    done = 0
    for f in sorted((f for f in faults if isinstance(f, BusOff)), key=lambda f: f.sample):
        loop.step(f.sample + 1 - done)
        done = f.sample + 1
        wait_for(lambda n=h.reopen_count: h.reopen_count > n)
    loop.step(N - done)


@pytest.mark.parametrize("case", list(CASES))
def test_link_health_counts_exactly_what_was_injected(rig, channel, case):
    faults = CASES[case]
    with SimLoop(rig, channel=channel, faults=faults) as loop:
        run(loop, faults)
        s = loop.collect()
        log = loop.rig.fault_log
        h = loop.acquisition.health
    bus = h.buses[loop.bus_name]
    missing = dict(log.dropped)
    for m, n in log.wrong_dlc.items():
        missing[m] = missing.get(m, 0) + n
    assert h.missing_frames == {f"rig/{m}": n for m, n in missing.items() if n}
    assert h.wrong_dlc == log.wrong_dlc
    assert h.unknown_ids == log.unknown_ids
    assert bus.error_frames == log.error_frames
    assert bus.bus_off_events == log.bus_off == bus.reopen_count
    assert h.samples_lost == log.silent_samples
    assert h.samples_complete + h.samples_incomplete + h.samples_lost == N
    assert len(s) == N - log.silent_samples
    assert h.duplicate_frames == {} and h.late_frames == {}
    assert bus.buffer_full == 0 and bus.stopped is None
    for m in MEMBERS:
        assert h.messages[m] == N - missing.get(m, 0)
    if case == "random-drops":
        assert log.frames_dropped > 20  # the drops really happened


def test_no_faults_no_counts(rig, channel):
    with SimLoop(rig, channel=channel) as loop:
        loop.step(300)
        loop.collect()
        h = loop.acquisition.health
    assert h.frames_lost == 0 and h.samples_complete == 300
    assert h.missing_frames == h.wrong_dlc == h.unknown_ids == {}


def test_injector_validates_faults():
    with pytest.raises(ValueError):
        FaultInjector([DropFrames("BRIDGE_F1", 0, count=0)])
    with pytest.raises(ValueError):
        FaultInjector([RandomDrops(1.5)])
    with pytest.raises(ValueError):
        FaultInjector([UnknownIds(0, 0x101)], names={0x101: "BRIDGE_F1"})
    with pytest.raises(ValueError):
        FaultInjector([CorruptDlc("BRIDGE_F1", 0, length=8)])


def test_duplicated_and_delayed_frames() -> None:
    """A duplicated frame goes out twice in its sample; a delayed one after the frames of the
    sample ``by`` later; both logged per message, nothing else touched."""
    import can

    from rigdaq.sim.faults import DelayFrames, DuplicateFrames, FaultInjector

    inj = FaultInjector(
        [DuplicateFrames("A", 1, 2), DelayFrames("B", 0, 1, by=2)], names={1: "A", 2: "B"}
    )

    def frames(k: int) -> list[can.Message]:
        return [can.Message(arbitration_id=i, data=[k]) for i in (1, 2)]

    sent = [[(m.arbitration_id, m.data[0]) for m in inj.apply(k, frames(k), 0.0)] for k in range(4)]
    assert sent == [
        [(1, 0)],
        [(1, 1), (1, 1), (2, 1)],
        [(1, 2), (1, 2), (2, 2), (2, 0)],
        [(1, 3), (2, 3)],
    ]
    assert inj.log.duplicated == {"A": 2} and inj.log.delayed == {"B": 1}
    assert inj.log.frames_dropped == 0
