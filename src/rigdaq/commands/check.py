"""``rigdaq check RIG``: validate a rig file with its calibrations and print a summary."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rigdaq.config import Rig


def register(sub: Any) -> None:
    p = sub.add_parser("check", help="validate a rig file and its calibrations; print a summary")
    p.add_argument("rig", help="rig file, e.g. rigs/multileaf-spring-only.yaml")
    p.add_argument("--calibration", metavar="DIR", help="calibration directory to use instead")
    p.add_argument("--sequence", metavar="SEQ", help="also check a sequence file against the rig")
    p.add_argument("--signals", default="rigs/signals.yaml", help="signal library of --sequence")
    p.add_argument(
        "--force", action="store_true", help="accept values outside their usual range (warned)"
    )
    p.set_defaults(func=run)


def summary(rig: Rig) -> str:
    """The text ``rigdaq check`` prints."""
    from rigdaq.bus.busload import MAX_LOAD, check_bus_load

    lines = [
        f"rig {rig.name}: {rig.spring} spring, {rig.setup} ({rig.path.name}, {rig.sha256[:19]})",
        f"hangers {rig.hangers.position}: front {rig.hangers.front * 1e3:.0f} mm, "
        f"rear {rig.hangers.rear * 1e3:.0f} mm, "
        f"loaded length {rig.hangers.loaded_length * 1e3:.0f} mm",
        f"amplifier: GF {rig.amplifier.gauge_factor:g}, nu {rig.amplifier.poisson:g}, "
        f"bridge {rig.amplifier.bridge}",
    ]
    for lc in rig.loadcells:
        g = lc.geometry
        lines.append(
            f"{lc.name} 6clc: det(A) {g.determinant:.4e} m^3, cond(A) {g.condition_number:.1f}"
        )
        if lc.matrix_path is not None:
            lines.append(f"  loads from the fitted matrix {lc.matrix_path.name} (not Eq A.5)")
        lines.append("  pos  cell        E [GPa]     A [mm^2]     E*A [MN]  area")
        for pos, cell in zip(("X1", "X2", "Y", "Z1", "Z2", "Z3"), lc.cells, strict=True):
            c = rig.calibrations[cell]
            e = c.youngs_modulus or 0.0
            lines.append(
                f"  {pos:<4} {cell:<6} {e / 1e9:12.2f} {c.area * 1e6:12.3f} "
                f"{e * c.area / 1e6:12.4f}  {'nominal' if c.area_nominal else 'measured'}"
            )
    lim = rig.limits
    lines += [
        f"limits: cell force {lim.cell_force / 1e3:.2f} kN, actuator force "
        f"[{lim.actuator_force[0] / 1e3:g}, {lim.actuator_force[1] / 1e3:g}] kN, stroke "
        f"[{lim.stroke[0] * 1e3:g}, {lim.stroke[1] * 1e3:g}] mm, velocity {lim.velocity:g} m/s, "
        f"acceleration {lim.acceleration:g} m/s^2, tracking error {lim.tracking_error * 1e3:g} mm",
    ]
    loads = check_bus_load(rig.can, file=rig.path)
    for b in rig.can.buses:
        load = loads[b.name]
        lines.append(
            f"bus {b.name}: {b.interface} {b.channel}, {b.bitrate / 1e3:g} kbit/s"
            f"{' FD' if b.fd else ''}, DBC {b.dbc.name}; load {load.frames_per_second:.0f} "
            f"frames/s, worst case {100 * load.load:.1f} % (limit {100 * MAX_LOAD:.0f} %)"
        )
        lines += [
            f"  CANopen node {n.name}: id {n.node_id}, EDS {n.eds.name}"
            + ("" if n.eds_encoding == "utf-8" else f" (read as {n.eds_encoding}, not UTF-8)")
            + f", mapping {n.mapping}, "
            f"heartbeat {n.heartbeat * 1e3:g} ms (lost after {n.heartbeat_timeout:g} s); "
            + "; ".join(t.describe() for t in n.tpdos)
            for n in b.canopen
        ]
    lines.append(f"sample rate {rig.can.sample_rate:g} Hz, setpoints {rig.can.setpoint.rate:g} Hz")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from rigdaq.config import load_rig
    from rigdaq.config.sequence import load_sequence
    from rigdaq.config.validate import signal_library, validate_rig
    from rigdaq.sequence.plan import checked_plan

    rig = load_rig(args.rig, args.calibration)
    warnings = validate_rig(rig, force=args.force)
    if args.sequence:
        checked_plan(load_sequence(args.sequence), rig, signal_library(args.signals)[0])
    print(summary(rig))
    for w in warnings:
        print(w)
    print("ok")
    return 0
