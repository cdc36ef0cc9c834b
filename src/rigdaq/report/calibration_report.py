"""The calibration report of a uni-axial cell: the content of a calibration certificate, in
Markdown, with its three plots (Kat 2012, App. A.1).

``report.md`` in the run directory: cell, reference cell, date, area and its source, E (minimax
and least squares), E*A, max and rms error in N and % of full scale, hysteresis, zero return,
shakedown cycles; ISO 376-style statistics of repeated runs when there are some (marked as not
an accredited calibration). Plots: ``calibration.png`` (cell vs reference force),
``calibration_error.png`` (error vs reference force), ``shakedown.png`` (offsets per cycle).
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

import numpy as np

from rigdaq.report import plots
from rigdaq.report.markdown import table

REPORT_NAME = "report.md"


def _rows(result: Any) -> list[list[object]]:
    mm, ls = result.minimax, result.lstsq
    pct = result.percent_of_full_scale
    return [
        ["area A", f"{result.area * 1e6:.4f} mm^2", result.area_source],
        ["E (minimax)", f"{mm.youngs_modulus / 1e9:.4f} GPa", "the calibrated value"],
        ["E (least squares)", f"{ls.youngs_modulus / 1e9:.4f} GPa", "for comparison"],
        ["E*A", f"{result.stiffness:.6g} N", ""],
        ["max error", f"{mm.max_error:.2f} N", f"{pct(mm.max_error):.4f} % of full scale"],
        ["rms error", f"{mm.rms_error:.2f} N", f"{pct(mm.rms_error):.4f} % of full scale"],
        ["full scale", f"{result.full_scale:.1f} N", "largest reference force"],
        ["hysteresis", f"{result.hysteresis:.2f} N", "loading - unloading, same reference"],
        ["zero return", f"{result.zero_return:+.2f} N", "after the calibration history"],
        ["shakedown cycles", str(result.shakedown_cycles), "after the zero-return check"],
        ["zero-return tolerance", f"{result.tolerance:g} N", "shakedown until below"],
    ]


def _iso_section(result: Any) -> list[str]:
    iso = result.iso376
    if iso is None:
        return []
    rows = [
        [f"{f:.1f}", b, bp, v, fc]
        for f, b, bp, v, fc in zip(
            iso.forces,
            iso.reproducibility,
            iso.repeatability,
            iso.reversibility,
            iso.interpolation,
            strict=True,
        )
    ]
    heads = ["force [N]", "b [%]", "b' [%]", "v [%]", "fc [%]"]
    moduli = ", ".join(f"{e / 1e9:.4f}" for e in (result.youngs_modulus, *result.repeat_moduli))
    return [
        "## ISO 376-style statistics of repeated runs",
        "",
        f"**{iso.note}.**",
        "",
        f"E of each run [GPa]: {moduli}; zero error f0 = {iso.zero:.4f} %.",
        "",
        table(heads, rows),
        "",
    ]


def write_report(
    run: Path, result: Any, data: Any, *, run_id: str = "", reference: str = ""
) -> Path:
    """Write ``report.md`` and its plots into ``run``; returns the report's path."""
    run = Path(run)
    ref = np.asarray(data.reference)
    plots.calibration(
        run / "calibration.png",
        ref,
        data.cell_force,
        title=f"{result.cell} against the reference cell",
    )
    plots.calibration_error(
        run / "calibration_error.png",
        ref,
        {"minimax": data.cell_force - ref, "least squares": data.lstsq_force - ref},
        title=f"{result.cell} calibration error",
    )
    offs = [*result.check_offsets, *(o for _, o in result.shakedown)]
    n_check = len(result.check_offsets)
    cycles = [*range(1, n_check + 1), *(n_check + c for c, _ in result.shakedown)]
    plots.shakedown_offsets(
        run / "shakedown.png",
        offs,
        cycles,
        tolerance=result.tolerance or None,
        title=f"{result.cell} zero offset after unloading",
    )
    lines = [
        f"# Calibration report: cell {result.cell}",
        "",
        f"- date: {dt.datetime.now(dt.UTC).date().isoformat()}",
        f"- run: {run_id}",
        f"- reference cell: {reference}",
        "- method: minimax fit of F = eps E A to the reference force, A trusted "
        "(Kat 2012, Eq A.1 and App. A.1)",
        "- not an accredited calibration",
        "",
        table(["quantity", "value", "note"], _rows(result)),
        "",
        "Zero-return offsets [N] after each check cycle: "
        + ", ".join(f"{o:+.2f}" for o in result.check_offsets),
        "",
        "Shakedown (cycles: offset [N]): "
        + (", ".join(f"{c}: {o:+.2f}" for c, o in result.shakedown) or "not needed"),
        "",
        "![cell vs reference](calibration.png)",
        "![error](calibration_error.png)",
        "![shakedown](shakedown.png)",
        "",
        *_iso_section(result),
    ]
    path = run / REPORT_NAME
    path.write_text("\n".join(lines))
    return path
