"""The default signal library (version 1), the same definitions as ``rigs/signals.yaml``.

Displacements in m (compression negative), forces in N, times in s, frequencies in Hz, phases
in degrees. Kat (2012) lost the exact offsets and amplitudes of signals 1 and 2 (digest
section 3, Decision); these values are rigdaq's, chosen for the multi-leaf spring (about -50 kN
near -32 mm, a working stroke of about 0 to -60 mm) and explained in ``docs/signals.md``.
A test keeps this constant equal to the YAML file.
"""

from __future__ import annotations

from typing import Any

__all__ = ["DEFAULT_LIBRARY"]


def _blocks(*rows: tuple[float, float, int]) -> list[dict[str, Any]]:
    return [{"offset": o, "amplitude": a, "cycles": n} for o, a, n in rows]


DEFAULT_LIBRARY: dict[str, Any] = {
    "version": 1,
    "sample_rate": 200.0,
    "signals": {
        "1": {
            "kind": "blocks",
            "quantity": "displacement",
            "description": "0.25 Hz blocks nesting in an outer loop -40..+2 mm (in-service)",
            "frequency": 0.25,
            "taper": 4.0,
            "transition": 4.0,
            "blocks": _blocks(
                (-0.019, 0.021, 3),
                (-0.019, 0.014, 3),
                (-0.019, 0.007, 3),
                (-0.019, 0.0035, 3),
                (-0.0105, 0.007, 3),
                (-0.028, 0.007, 3),
                (-0.019, 0.021, 2),
            ),
        },
        "1m": {
            "kind": "blocks",
            "quantity": "displacement",
            "description": "modified signal 1, never extends: outer loop -40..-1 mm (spring only)",
            "frequency": 0.25,
            "taper": 4.0,
            "transition": 4.0,
            "blocks": _blocks(
                (-0.0205, 0.0195, 3),
                (-0.0205, 0.014, 3),
                (-0.0205, 0.007, 3),
                (-0.0205, 0.0035, 3),
                (-0.0105, 0.007, 3),
                (-0.028, 0.007, 3),
                (-0.0205, 0.0195, 2),
            ),
        },
        "1m-short": {
            "kind": "blocks",
            "quantity": "displacement",
            "description": "modified signal 1 shortened for demos: outer, inner and offset loop",
            "frequency": 0.25,
            "taper": 4.0,
            "transition": 4.0,
            "blocks": _blocks(
                (-0.0205, 0.0195, 2),
                (-0.0205, 0.007, 2),
                (-0.028, 0.007, 1),
            ),
        },
        "2": {
            "kind": "blocks",
            "quantity": "displacement",
            "description": "0.25 Hz static-load steps, 5.5 mm amplitude, outer loop -40..-3 mm",
            "frequency": 0.25,
            "taper": 4.0,
            "transition": 4.0,
            "blocks": _blocks(
                (-0.0215, 0.0185, 3),
                (-0.009, 0.0055, 3),
                (-0.016, 0.0055, 3),
                (-0.023, 0.0055, 3),
                (-0.03, 0.0055, 3),
                (-0.0215, 0.0105, 3),
                (-0.0215, 0.0185, 2),
            ),
        },
        "3": {
            "kind": "random",
            "quantity": "displacement",
            "description": "band-limited random 0.6 Hz, compression only, rms 19.2 mm",
            "bandwidth": 0.6,
            "rms": 0.0192,
            "sign": "compression",
            "duration": 600.0,
            "taper": 10.0,
            "seed": 0,
        },
        "3-short": {
            "kind": "random",
            "quantity": "displacement",
            "description": "signal 3 shortened to 60 s for demos (same bandwidth, rms and sign)",
            "bandwidth": 0.6,
            "rms": 0.0192,
            "sign": "compression",
            "duration": 60.0,
            "taper": 5.0,
            "seed": 0,
        },
        "4": {
            "kind": "random",
            "quantity": "displacement",
            "description": "band-limited random 0.6 Hz, compression and extension, rms 16.9 mm",
            "bandwidth": 0.6,
            "rms": 0.0169,
            "sign": "both",
            "offset_std": -1.0,
            "duration": 600.0,
            "taper": 10.0,
            "seed": 0,
        },
        "5": {
            "kind": "random",
            "quantity": "displacement",
            "description": "band-limited random 0.6 Hz, extension only, rms 23 mm",
            "bandwidth": 0.6,
            "rms": 0.023,
            "sign": "extension",
            "duration": 600.0,
            "taper": 10.0,
            "seed": 0,
        },
        "sine-0.05": {
            "kind": "sine",
            "quantity": "displacement",
            "description": "constant-amplitude sine 0.05 Hz, -19 +- 14 mm",
            "frequency": 0.05,
            "offset": -0.019,
            "amplitude": 0.014,
            "cycles": 3,
            "taper": 20.0,
        },
        "sine-0.5": {
            "kind": "sine",
            "quantity": "displacement",
            "description": "constant-amplitude sine 0.5 Hz, -19 +- 14 mm",
            "frequency": 0.5,
            "offset": -0.019,
            "amplitude": 0.014,
            "cycles": 10,
            "taper": 4.0,
        },
        "sweep": {
            "kind": "sweep",
            "quantity": "displacement",
            "description": "logarithmic sine sweep 0.05 -> 4 Hz, -19 +- 5 mm",
            "f0": 0.05,
            "f1": 4.0,
            "duration": 300.0,
            "method": "logarithmic",
            "offset": -0.019,
            "amplitude": 0.005,
            "taper": 20.0,
        },
        "shakedown": {
            "kind": "sine",
            "quantity": "force",
            "description": "cell shakedown: 22,300 N about -22,300 N at 0.5 Hz, 70 cycles",
            "frequency": 0.5,
            "offset": -22300.0,
            "amplitude": 22300.0,
            "cycles": 70,
            "phase": 90.0,
            "taper": 0.0,
        },
        "calibration": {
            "kind": "history",
            "quantity": "force",
            "description": "cell calibration: -39,639 N to +19,819.6 N, reversals and dwells",
            "rate": 4000.0,
            "levels": [
                [0.0, 5.0],
                [-9909.75, 5.0],
                [-19819.5, 5.0],
                [-29729.25, 5.0],
                [-39639.0, 10.0],
                [-29729.25, 5.0],
                [-19819.5, 5.0],
                [-9909.75, 5.0],
                [0.0, 10.0],
                [9909.8, 5.0],
                [19819.6, 10.0],
                [9909.8, 5.0],
                [0.0, 10.0],
                [-19819.5, 5.0],
                [-39639.0, 5.0],
                [-9909.75, 5.0],
                [-29729.25, 5.0],
                [0.0, 10.0],
            ],
        },
    },
}
