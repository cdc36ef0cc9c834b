"""Markdown pieces of a run report: plain tables and the model-comparison table of all metrics."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy.typing as npt

from rigdaq.analysis.metrics import all_metrics

METRIC_HEADERS = (
    "model",
    "S&G M [%]",
    "S&G P [%]",
    "S&G C [%]",
    "Russell M [%]",
    "Russell P [%]",
    "Russell C [%]",
    "m%REm [%] (P)",
    "m%REs (P)",
)
COMPARISON_KEYS = tuple(
    f"{metric}_{part}"
    for metric in ("sg", "russell")
    for part in ("magnitude", "phase", "comprehensive")
)
"""The keys of :func:`rigdaq.analysis.metrics.all_metrics` behind the S&G and Russell columns."""


def _cell(value: object) -> str:
    text = f"{value:.4g}" if isinstance(value, float) else str(value)
    return text.replace("|", "\\|")


def table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub-flavoured Markdown table; floats print with 4 significant digits.

    Examples
    --------
    >>> print(table(["model", "C [%]"], [["EPLS", 3.14159]]))
    | model | C [%] |
    |---|---|
    | EPLS | 3.142 |
    """
    lines = [
        "| " + " | ".join(_cell(h) for h in headers) + " |",
        "|" + "---|" * len(headers),
    ]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def metrics_table(
    measured: npt.ArrayLike,
    predictions: Mapping[str, npt.ArrayLike],
    level: float = 10.0,
    threshold: float = 100.0,
    noise_floor: float = 0.0,
    seconds: Mapping[str, float] | None = None,
) -> str:
    """All metrics of Kat (2012) ch. 5 for several models against one measured history.

    Parameters
    ----------
    measured : array_like
        Measured history (1-D).
    predictions : mapping of str to array_like
        Model name -> predicted history of the same length.
    level, threshold, noise_floor : float
        As :func:`rigdaq.analysis.metrics.modified_re`; one setting for every model, since
        m%RE compares models only at the same threshold.
    seconds : mapping of str to float, optional
        Model name -> evaluation time measured in the same run; adds a time column.

    Examples
    --------
    >>> print(metrics_table([1.0, -2.0, 4.0], {"x1.2": [1.2, -2.4, 4.8]}).splitlines()[2])
    | x1.2 | 20.00 | 0.00 | 20.00 | 13.57 | 0.00 | 12.02 | 20 (100) | 10% (0) |
    """
    headers = list(METRIC_HEADERS) + (["time [s]"] if seconds is not None else [])
    rows = []
    for name, predicted in predictions.items():
        m = all_metrics(measured, predicted, noise_floor, level, threshold)
        row: list[object] = [name]
        row += [f"{m[k]:.2f}" for k in COMPARISON_KEYS]
        row += [f"{m['mre_mean']:.4g} ({m['mre_p_mean']:.4g})"]
        row += [f"{level:g}% ({m['mre_p_level']:.4g})"]
        if seconds is not None:
            row.append(float(seconds.get(name, float("nan"))))
        rows.append(row)
    notes = f"m%RE at threshold {threshold:g}%, noise floor {noise_floor:g}"
    return table(headers, rows) + f"\n\n{notes}"
