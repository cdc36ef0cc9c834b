"""How fast a stalled runner freezes the SETPOINT counter and trips the actuator (real timeouts).

    python bench/bench_counter_freeze.py [--trials 10]

The real-time driver on the virtual bus (500 Hz, the virtual rig's real 100 ms counter
timeout) is fed run-mode values as the runner feeds them, then the feeding stops. Reported over
the trials: the time from the stall to the last new counter value sent (bounded by the driver's
80 ms buffer), the values sent after the stall, and the time from the stall to the first
ACTUATOR_FB frame with the tripped bit (counter freeze + the actuator's 100 ms). The baseline
is the bound itself: 80 ms of values, and 80 + 100 ms to the trip.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import RIG

from rigdaq.bus.setpoint import MODE_RUN, SetpointCodec
from rigdaq.config import load_rig
from rigdaq.sim.drivers import realtime_driver


def trial(rig, n: int) -> tuple[float, int, float]:
    driver = realtime_driver(rig, channel=f"bench-freeze-{n}")
    codec = SetpointCodec(driver.config.bus(driver.config.setpoint.bus).dbc)
    try:
        sent = []
        for _ in range(5):
            driver.advance(np.full(50, -0.001), MODE_RUN)
            sent += driver.sent()
            driver.poll()
        stalled = time.time()
        tripped_at = np.nan
        while time.time() - stalled < 0.6:
            block = driver.poll().samples
            bit = block.values.get("ACTUATOR_FB.tripped")
            if bit is not None and np.isnan(tripped_at) and np.nansum(bit) > 0:
                tripped_at = float(block.arrival[np.argmax(np.nan_to_num(bit) > 0)])
            time.sleep(0.01)
        sent += driver.sent()
    finally:
        driver.close()
    t = np.array([m.timestamp for m in sent])
    c = np.array([codec.decode(m).counter for m in sent])
    new = np.flatnonzero(np.diff(c) != 0) + 1
    return (
        float(t[new[-1]] - stalled),
        int(np.count_nonzero(t[new] > stalled)),
        tripped_at - stalled,
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=10)
    a = ap.parse_args()
    rig = load_rig(RIG)
    freeze, values, trip = np.array([trial(rig, i) for i in range(a.trials)]).T
    print(
        f"counter frozen {np.median(freeze) * 1e3:.0f} ms (max {freeze.max() * 1e3:.0f}) after "
        f"the stall, {np.median(values):.0f} values (max {values.max():.0f}) vs the 80 ms / 40 "
        f"bound: {freeze.max() / 0.08:.2f}x"
    )
    print(
        f"actuator tripped {np.nanmedian(trip) * 1e3:.0f} ms (max {np.nanmax(trip) * 1e3:.0f}) "
        f"after the stall vs 180 ms: {np.nanmax(trip) / 0.18:.2f}x; "
        f"{int(np.isnan(trip).sum())} of {a.trials} without a trip"
    )


if __name__ == "__main__":
    main()
