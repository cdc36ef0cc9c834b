"""``rigdaq signals list|plot|export``: library signals as a table, a PNG or a drive file.

The library is ``rigs/signals.yaml`` under the current directory (the built-in copy when there
is none) or ``--library PATH``. Exports never overwrite a file unless ``--force`` is given.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rigdaq import __version__
from rigdaq.errors import ConfigError, RigdaqError

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from rigdaq.signals import SignalDefinition, SignalLibrary

DEFAULT_PATH = Path("rigs") / "signals.yaml"
BUILT_IN = "<built-in signal library>"
#: display scale and unit per quantity (SI in files, mm and kN on screen)
DISPLAY = {"displacement": (1e3, "mm"), "force": (1e-3, "kN")}


def register(sub: Any) -> None:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--library", metavar="PATH", help=f"signal library file (default {DEFAULT_PATH})"
    )
    output = argparse.ArgumentParser(add_help=False)
    output.add_argument("name", help="signal name, e.g. 1, 1m, 3, sweep, shakedown")
    output.add_argument("--out", required=True, metavar="FILE", help="file to write")
    output.add_argument("--rate", type=float, metavar="HZ", help="sample rate (library default)")
    output.add_argument("--seed", type=int, help="seed of a random signal (library default)")
    output.add_argument("--force", action="store_true", help="overwrite an existing file")
    p = sub.add_parser("signals", help="list, plot and export the signals of the signal library")
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    ls = actions.add_parser("list", parents=[common], help="list the signals with their extremes")
    ls.set_defaults(func=run_list)
    plot = actions.add_parser("plot", parents=[common, output], help="plot a signal to a PNG")
    plot.set_defaults(func=run_plot)
    export = actions.add_parser(
        "export", parents=[common, output], help="write a drive file for a controller"
    )
    export.add_argument("--format", required=True, choices=("csv", "hdf5"), help="file format")
    export.set_defaults(func=run_export)


def load_library(path: str | None) -> tuple[SignalLibrary, dict[str, Any], str]:
    """The parsed library, its plain dict and where it came from."""
    import yaml

    from rigdaq.signals import DEFAULT_LIBRARY, default_library, parse_library

    if path is None and not DEFAULT_PATH.is_file():
        return default_library(), DEFAULT_LIBRARY, BUILT_IN
    source = Path(path) if path is not None else DEFAULT_PATH
    try:
        data = yaml.safe_load(source.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(source, "", exc.strerror, "a readable signal library file") from None
    except yaml.YAMLError as exc:
        raise ConfigError(source, "", str(exc).splitlines()[0], "valid YAML") from None
    return parse_library(data, str(source)), data, str(source)


def list_text(library: SignalLibrary, source: str) -> str:
    """The table ``rigdaq signals list`` prints."""
    rate = library.sample_rate
    lines = [
        f"signal library {source}, version {library.version}, {len(library.signals)} signals"
        f" (extremes at {rate:g} Hz)",
        f"{'name':<12} {'kind':<8} {'duration':>9} {'min':>10} {'max':>10}  description",
    ]
    for name, definition in library.signals.items():
        t, y = definition.generate(rate)
        scale, unit = DISPLAY[definition.quantity]
        lines.append(
            f"{name:<12} {definition.kind:<8} {t[-1]:7.1f} s {y.min() * scale:+7.2f} {unit:<2}"
            f" {y.max() * scale:+7.2f} {unit:<2}  {definition.description}"
        )
    return "\n".join(lines)


def run_list(args: argparse.Namespace) -> int:
    library, _, source = load_library(args.library)
    print(list_text(library, source))
    return 0


def run_plot(args: argparse.Namespace) -> int:
    library, _, _ = load_library(args.library)
    definition = library.get(args.name)
    t, y = definition.generate(args.rate or library.sample_rate, args.seed)
    png = _plot_png(definition, t, y)
    _write_bytes(Path(args.out), png, args.force)
    print(f"wrote {args.out}: signal {args.name}, {t.size} samples, {t[-1]:g} s")
    return 0


def run_export(args: argparse.Namespace) -> int:
    library, data, source = load_library(args.library)
    definition = library.get(args.name)
    rate = args.rate or library.sample_rate
    t, y = definition.generate(rate, args.seed)
    out = Path(args.out)
    if args.format == "csv":
        _write_bytes(out, _csv_bytes(definition, t, y), args.force)
    else:
        attrs = _attributes(definition, data, source, rate, args.seed)
        _write_hdf5(out, definition, t, y, attrs, args.force)
    from rigdaq.signals import UNITS

    unit = UNITS[definition.quantity]
    print(
        f"wrote {out}: signal {args.name}, {t.size} samples at {rate:g} Hz, {t[-1]:g} s,"
        f" {definition.quantity} [{unit}]"
    )
    return 0


def _plot_png(
    definition: SignalDefinition, t: NDArray[np.float64], y: NDArray[np.float64]
) -> bytes:
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    scale, unit = DISPLAY[definition.quantity]
    fig = Figure(figsize=(10.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(t, y * scale, linewidth=0.8)
    ax.axhline(0.0, color="0.5", linewidth=0.6)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{definition.quantity} [{unit}] (compression negative)")
    ax.set_title(f"signal {definition.name}: {definition.description}")
    ax.grid(True, linewidth=0.3)
    buffer = io.BytesIO()
    FigureCanvasAgg(fig).print_png(buffer)
    return buffer.getvalue()


def _csv_bytes(
    definition: SignalDefinition, t: NDArray[np.float64], y: NDArray[np.float64]
) -> bytes:
    from rigdaq.signals import UNITS

    header = f"time_s,{definition.quantity}_{UNITS[definition.quantity]}\n"
    rows = "".join(f"{a:.10g},{b:.10g}\n" for a, b in zip(t.tolist(), y.tolist(), strict=True))
    return (header + rows).encode()


def _write_bytes(out: Path, content: bytes, force: bool) -> None:
    try:
        with out.open("wb" if force else "xb") as fh:
            fh.write(content)
    except FileExistsError:
        raise RigdaqError(f"{out} exists; refusing to overwrite it (use --force)") from None
    except OSError as exc:
        raise RigdaqError(f"cannot write {out}: {exc.strerror}") from None


def _attributes(
    definition: SignalDefinition, data: dict[str, Any], source: str, rate: float, seed: int | None
) -> dict[str, Any]:
    attrs: dict[str, Any] = {
        "signal": definition.name,
        "kind": definition.kind,
        "quantity": definition.quantity,
        "description": definition.description,
        "sample_rate": rate,
        "sample_rate_units": "Hz",
        "library": source,
        "library_version": int(data["version"]),
        "definition": json.dumps(data["signals"][definition.name], sort_keys=True),
        "sign_convention": "compression negative",
        "software": f"rigdaq {__version__}",
    }
    if seed is not None:
        attrs["seed"] = seed
    return attrs


def _write_hdf5(
    out: Path,
    definition: SignalDefinition,
    t: NDArray[np.float64],
    y: NDArray[np.float64],
    attrs: dict[str, Any],
    force: bool,
) -> None:
    import h5py

    from rigdaq.signals import UNITS

    if out.exists() and not force:
        raise RigdaqError(f"{out} exists; refusing to overwrite it (use --force)")
    try:
        with h5py.File(out, "w" if force else "x") as fh:
            fh.attrs.update(attrs)
            for name, values, unit in (
                ("time", t, "s"),
                (definition.quantity, y, UNITS[definition.quantity]),
            ):
                ds = fh.create_dataset(
                    name, data=values, chunks=True, compression="gzip", shuffle=True
                )
                ds.attrs["units"] = unit
    except OSError as exc:
        raise RigdaqError(f"cannot write {out}: {exc}") from None
