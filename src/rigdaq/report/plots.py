"""PNG figures of a run report: force-displacement, time histories, errors, 6clc loads, calibration.

Every function takes arrays and a path, draws on its own :class:`matplotlib.figure.Figure` with
the Agg canvas (no pyplot, no global state, no display needed) and writes one PNG of exactly
``size`` inches x ``dpi`` pixels. Nothing here reads rigdaq files; the caller names the path.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rigdaq.errors import SignalError

DEFAULT_SIZE = (8.0, 6.0)
DEFAULT_DPI = 100
LOAD_NAMES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
LOAD_UNITS = ("N", "N", "N", "N.m", "N.m", "N.m")

PathArg = str | PathLike[str]


def _figure(size: tuple[float, float], dpi: int) -> Figure:
    figure = Figure(figsize=size, dpi=dpi, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Figure, path: PathArg) -> Path:
    target = Path(path)
    figure.savefig(target, format="png")
    return target


def _array(values: npt.ArrayLike, name: str) -> npt.NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise SignalError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    return arr


def _same_length(**arrays: npt.NDArray[np.float64]) -> None:
    lengths = {name: a.shape[0] for name, a in arrays.items()}
    if len(set(lengths.values())) > 1:
        raise SignalError(f"arrays to plot differ in length: {lengths}")


def force_displacement(
    path: PathArg,
    x: npt.ArrayLike,
    force: npt.ArrayLike,
    model_force: Mapping[str, npt.ArrayLike] | None = None,
    layered: tuple[float, float] | None = None,
    title: str = "Force-displacement",
    size: tuple[float, float] = DEFAULT_SIZE,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Measured force against displacement, with model overlays and the layered lines.

    Parameters
    ----------
    path : str or path-like
        PNG to write.
    x, force : array_like
        Displacement [m] and measured force [N] (compression negative).
    model_force : mapping of str to array_like, optional
        Model name -> predicted force on the same displacement.
    layered : (kL, kUL), optional
        Layered stiffnesses [N/m]; draws F = kL x and F = kUL x through the origin
        (Kat (2012) ch. 3 §2).
    """
    xs, fs = _array(x, "x"), _array(force, "force")
    _same_length(x=xs, force=fs)
    figure = _figure(size, dpi)
    ax = figure.add_subplot()
    ax.plot(xs * 1e3, fs * 1e-3, color="0.2", lw=1.2, label="measured")
    for name, predicted in (model_force or {}).items():
        ps = _array(predicted, name)
        _same_length(x=xs, **{name: ps})
        ax.plot(xs * 1e3, ps * 1e-3, lw=1.0, ls="--", label=name)
    if layered is not None:
        line = np.array([min(xs.min(), 0.0), max(xs.max(), 0.0)])
        for stiffness, label in zip(layered, ("kL (loading)", "kUL (unloading)"), strict=True):
            ax.plot(line * 1e3, stiffness * line * 1e-3, lw=0.8, ls=":", label=f"layered {label}")
    _decorate(ax, "displacement [mm]", "force [kN]", title)
    return _save(figure, path)


def _decorate(ax: Axes, xlabel: str, ylabel: str, title: str, legend: bool = True) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, lw=0.4, alpha=0.6)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")


def time_histories(
    path: PathArg,
    t: npt.ArrayLike,
    series: Mapping[str, npt.ArrayLike],
    ylabel: str = "force [N]",
    title: str = "Time histories",
    size: tuple[float, float] = DEFAULT_SIZE,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Several histories against time [s] on one axis (e.g. measured and predicted force)."""
    ts = _array(t, "t")
    if not series:
        raise SignalError("time_histories needs at least one series")
    figure = _figure(size, dpi)
    ax = figure.add_subplot()
    for name, values in series.items():
        vs = _array(values, name)
        _same_length(t=ts, **{name: vs})
        ax.plot(ts, vs, lw=1.0, label=name)
    _decorate(ax, "time [s]", ylabel, title)
    return _save(figure, path)


def error_history(
    path: PathArg,
    t: npt.ArrayLike,
    measured: npt.ArrayLike,
    predicted: Mapping[str, npt.ArrayLike],
    relative_error: Mapping[str, npt.ArrayLike] | None = None,
    title: str = "Prediction error",
    size: tuple[float, float] = DEFAULT_SIZE,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Error p - m [N] against time and, if given, the preprocessed |%RE| below it.

    ``relative_error`` maps model names to |%RE| histories (e.g. from
    :func:`rigdaq.analysis.metrics.relative_error`), drawn on a second axis.
    """
    ts, ms = _array(t, "t"), _array(measured, "measured")
    _same_length(t=ts, measured=ms)
    figure = _figure(size, dpi)
    rows = 2 if relative_error else 1
    axes = figure.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    for name, values in predicted.items():
        ps = _array(values, name)
        _same_length(t=ts, **{name: ps})
        axes[0].plot(ts, ps - ms, lw=0.8, label=name)
    _decorate(axes[0], "" if rows == 2 else "time [s]", "error p - m [N]", title)
    if relative_error:
        for name, values in relative_error.items():
            rs = _array(values, name)
            _same_length(t=ts, **{name: rs})
            axes[1].plot(ts, rs, lw=0.8, label=name)
        _decorate(axes[1], "time [s]", "|%RE| [%]", "")
    return _save(figure, path)


def _loads(values: npt.ArrayLike, name: str, n: int) -> npt.NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != (n, 6):
        raise SignalError(f"{name} must have shape ({n}, 6) (Fx..Mz), got {arr.shape}")
    return arr


def six_component_loads(
    path: PathArg,
    t: npt.ArrayLike,
    front: npt.ArrayLike,
    rear: npt.ArrayLike,
    predicted_front: npt.ArrayLike | None = None,
    predicted_rear: npt.ArrayLike | None = None,
    title: str = "Six-component loads",
    size: tuple[float, float] = (11.0, 12.0),
    dpi: int = DEFAULT_DPI,
) -> Path:
    """The six equivalent loads of the front and rear 6clc (Eq A.5), one panel each.

    ``front`` and ``rear`` have shape (N, 6) in load order Fx, Fy, Fz, Mx, My, Mz; predicted
    loads of the same shape (e.g. hanger Model 1 or 2) are overlaid dashed, so that all six
    components are compared, as Kat (2012) ch. 4 warns.
    """
    ts = _array(t, "t")
    columns = {"front": _loads(front, "front", ts.size), "rear": _loads(rear, "rear", ts.size)}
    predicted = {"front": predicted_front, "rear": predicted_rear}
    figure = _figure(size, dpi)
    axes = figure.subplots(6, 2, sharex=True, squeeze=False)
    figure.suptitle(title)
    for col, side in enumerate(("front", "rear")):
        model = predicted[side]
        model_loads = None if model is None else _loads(model, f"predicted_{side}", ts.size)
        for row, (name, unit) in enumerate(zip(LOAD_NAMES, LOAD_UNITS, strict=True)):
            ax = axes[row, col]
            ax.plot(ts, columns[side][:, row], lw=0.8, color="0.2", label="measured")
            if model_loads is not None:
                ax.plot(ts, model_loads[:, row], lw=0.8, ls="--", label="model")
            xlabel = "time [s]" if row == 5 else ""
            _decorate(ax, xlabel, f"{name} [{unit}]", f"{side} 6clc" if row == 0 else "",
                      legend=row == 0)  # fmt: skip
    return _save(figure, path)


def calibration(
    path: PathArg,
    reference_force: npt.ArrayLike,
    cell_force: npt.ArrayLike,
    title: str = "Calibration against the reference cell",
    size: tuple[float, float] = DEFAULT_SIZE,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Cell force against reference force [N] with the 1:1 line (Kat (2012) App. A.1)."""
    ref, cell = _array(reference_force, "reference_force"), _array(cell_force, "cell_force")
    _same_length(reference_force=ref, cell_force=cell)
    figure = _figure(size, dpi)
    ax = figure.add_subplot()
    ax.plot(ref * 1e-3, cell * 1e-3, lw=1.0, label="cell")
    ends = np.array([min(ref.min(), cell.min()), max(ref.max(), cell.max())]) * 1e-3
    ax.plot(ends, ends, lw=0.8, ls=":", color="0.3", label="1:1")
    _decorate(ax, "reference force [kN]", "cell force [kN]", title)
    return _save(figure, path)


def calibration_error(
    path: PathArg,
    reference_force: npt.ArrayLike,
    error: Mapping[str, npt.ArrayLike],
    title: str = "Calibration error",
    size: tuple[float, float] = DEFAULT_SIZE,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Cell minus reference force [N] against reference force, one line per fit or cell."""
    ref = _array(reference_force, "reference_force")
    figure = _figure(size, dpi)
    ax = figure.add_subplot()
    for name, values in error.items():
        es = _array(values, name)
        _same_length(reference_force=ref, **{name: es})
        ax.plot(ref * 1e-3, es, lw=0.8, label=name)
    ax.axhline(0.0, lw=0.6, color="0.3")
    _decorate(ax, "reference force [kN]", "error [N]", title)
    return _save(figure, path)


def shakedown_offsets(
    path: PathArg,
    offsets: npt.ArrayLike,
    cycles: Sequence[int] | npt.ArrayLike | None = None,
    tolerance: float | None = None,
    title: str = "Shakedown: zero offset after unloading",
    size: tuple[float, float] = DEFAULT_SIZE,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Zero offset [N] after each unloading against cycle number (Kat (2012) App. A.1 step 2).

    ``tolerance`` draws the +-band within which the cell counts as returned to zero.
    """
    off = _array(offsets, "offsets")
    cyc = np.arange(1.0, off.size + 1.0) if cycles is None else _array(cycles, "cycles")
    _same_length(offsets=off, cycles=cyc)
    figure = _figure(size, dpi)
    ax = figure.add_subplot()
    ax.plot(cyc, off, marker="o", ms=3, lw=0.8, label="offset")
    if tolerance is not None:
        for sign in (-1.0, 1.0):
            ax.axhline(sign * tolerance, lw=0.6, ls="--", color="tab:red")
    ax.axhline(0.0, lw=0.6, color="0.3")
    _decorate(ax, "cycle", "offset [N]", title, legend=False)
    return _save(figure, path)
