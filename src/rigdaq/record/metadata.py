"""Run metadata records: the exact rig, DBC, calibrations, sequence, signals and software.

Each record is a name and a {key: text} map, stored as MCAP metadata records and under
``/meta`` in the HDF5 file; file contents are embedded whole with their sha256 so a run can be
re-processed (and audited) without the original files.
"""

from __future__ import annotations

import hashlib
import platform
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

from rigdaq import __version__
from rigdaq.canmodel.dbc import read_dbc_text
from rigdaq.config import Rig
from rigdaq.config._reader import NAME, parse_yaml, read_text
from rigdaq.config.rig import parse_rig
from rigdaq.errors import ConfigError, RecordingError, shown

__all__ = ["Metadata", "plain_name", "rebuild_rig", "run_metadata", "sha256_text"]

Metadata = dict[str, dict[str, str]]


def sha256_text(text: str | bytes) -> str:
    """``sha256:<hex>`` of a text's UTF-8 bytes (the format of ``rigdaq.config`` hashes)."""
    data = text.encode() if isinstance(text, str) else text
    return "sha256:" + hashlib.sha256(data).hexdigest()


def file_record(
    path: Path, key: str = "text", read: Callable[[Path], str] = read_text
) -> dict[str, str]:
    """A file's record: its path, its text under ``key`` and the text's sha256."""
    text = read(path)
    return {"path": str(path), "sha256": sha256_text(text), key: text}


def _software() -> dict[str, str]:
    import can
    import h5py
    import mcap
    import numpy

    return {
        "rigdaq": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numpy": numpy.__version__,
        "python-can": can.__version__,
        "h5py": h5py.__version__,
        "hdf5": h5py.version.hdf5_version,
        "mcap": getattr(mcap, "__version__", "") or _dist_version("mcap"),
    }


def _dist_version(name: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return ""


def run_metadata(
    rig: Rig,
    *,
    run_id: str = "",
    start_ns: int = 0,
    sequence: str | Path | None = None,
    signals: str | Path | None = None,
    extra: Mapping[str, Mapping[str, str]] | None = None,
) -> Metadata:
    """The metadata records of a run (pass to ``FrameRecorder(metadata=...)`` and RunFile).

    Records: ``run`` (id, start), ``rig`` (name, path, sha256, yaml), ``dbc/<bus>``,
    ``eds/<bus>/<node>`` (the EDS of each CANopen node),
    ``calibration/<cell>`` (yaml + sha256), ``matrix/<6clc>`` (a fitted 6clc matrix the rig
    uses, yaml + sha256), ``sequence`` and ``signals`` (yaml text, if
    given as text or a path), ``software`` (versions), then ``extra`` as given.
    """
    out: Metadata = {
        "run": {"id": run_id, "start_ns": str(start_ns)},
        "rig": {"name": rig.name, **file_record(rig.path, "yaml"), "sha256": rig.sha256},
    }
    for b in rig.can.buses:
        out[f"dbc/{b.name}"] = file_record(b.dbc, read=read_dbc_text)
        for node in b.canopen:
            text = node.text()[0]  # the text the node was loaded from, in any encoding
            out[f"eds/{b.name}/{node.name}"] = {
                "path": str(node.eds),
                "sha256": sha256_text(text),
                "text": text,
            }
    for cell, cal in sorted(rig.calibrations.items()):
        out[f"calibration/{cell}"] = {**file_record(cal.path, "yaml"), "sha256": cal.sha256}
    for lc in rig.loadcells:
        if lc.matrix_path is not None:
            out[f"matrix/{lc.name}"] = file_record(lc.matrix_path, "yaml")
    for name, src in (("sequence", sequence), ("signals", signals)):
        if src is None:
            continue
        if isinstance(src, Path):
            out[name] = file_record(src, "yaml")
        else:
            out[name] = {"path": "", "sha256": sha256_text(src), "yaml": src}
    out["software"] = _software()
    for k, v in (extra or {}).items():
        out[k] = dict(v)
    return out


def _record_text(meta: Mapping[str, Mapping[str, str]], name: str, key: str) -> str:
    rec = meta.get(name)
    if not isinstance(rec, Mapping) or not isinstance(rec.get(key), str):
        raise RecordingError(f"the run's metadata has no {shown(name)} record with its {key}")
    return rec[key]


def plain_name(name: object, *, source: object, key: str) -> str:
    """``name`` if it is a :data:`~rigdaq.config._reader.NAME`, fit to become a file name.

    Every name taken from a recording is data: each use of one as (part of) a file name goes
    through this check first, so nothing is written or read outside the run (or the reader's
    own folder). ``source`` is the run file read and ``key`` where in its metadata the name is.

    Raises
    ------
    RecordingError
        ``name`` is not a name (a path, absolute or with ``..``, an empty or odd string).
    """
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise RecordingError(
            f"{source}: metadata {key}: got {shown(name)}: not a name; expected a plain file "
            "name inside the run (a letter, then letters, digits, '_' or '-'); refused, "
            "nothing written"
        )
    return name


def _write_inside(base: Path, name: str, text: str) -> None:
    """Write ``base/name`` (a new file), refusing any path that leaves ``base``."""
    path = base / name
    if path.resolve().parent != base.resolve():
        raise RecordingError(f"refused to write {shown(name)} outside {base}")
    with open(path, "x", encoding="utf-8") as f:
        f.write(text)


def _mapping(value: Any, what: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise RecordingError(f"the run's recorded rig has no {what} mapping")
    return value


def _write_buses(
    meta: Mapping[str, Mapping[str, str]], data: dict[str, Any], base: Path, source: str | Path
) -> None:
    """Write each bus's recorded DBC and its CANopen nodes' EDS files under ``base`` and point
    the rig data at them."""
    for name, bus in _mapping(_mapping(data.get("can"), "can").get("buses"), "buses").items():
        plain_name(name, source=source, key="rig (can.buses)")
        _write_inside(base, f"{name}.dbc", _record_text(meta, f"dbc/{name}", "text"))
        _mapping(bus, f"can.buses.{name}")["dbc"] = f"{name}.dbc"
        if "canopen" in bus:
            where = f"can.buses.{name}.canopen.nodes"
            for node, spec in _mapping(_mapping(bus["canopen"], where).get("nodes"), where).items():
                plain_name(node, source=source, key=f"rig ({where})")
                text = _record_text(meta, f"eds/{name}/{node}", "text")
                _write_inside(base, f"{name}-{node}.eds", text)
                _mapping(spec, f"{where}.{node}")["eds"] = f"{name}-{node}.eds"


def _write_calibrations(
    meta: Mapping[str, Mapping[str, str]],
    loadcells: Mapping[str, Any],
    cal_dir: Path,
    source: str | Path,
) -> None:
    """Write the recorded calibration of every cell the 6clcs assign into ``cal_dir``."""
    for lc in loadcells.values():
        for cell in _mapping(_mapping(lc, "6clc").get("cells"), "cells").values():
            plain_name(cell, source=source, key="rig (a 6clc's cells)")
            text = _record_text(meta, f"calibration/{cell}", "yaml")
            if not (cal_dir / f"{cell}.yaml").exists():
                _write_inside(cal_dir, f"{cell}.yaml", text)


def rebuild_rig(
    meta: Mapping[str, Mapping[str, str]],
    workdir: Path,
    calibration_dir: Path | None = None,
    source: str | Path = "the run's metadata",
) -> Rig:
    """The rig a run was recorded with, from its embedded metadata.

    The rig YAML, its DBC files, the EDS files of its CANopen nodes and (unless
    ``calibration_dir`` is given) the calibrations of the cells it assigns are written under
    ``workdir`` (which must outlive the returned rig: its DBC and EDS paths point there) and
    loaded from there; the virtual-rig simulation file is not
    needed and dropped. Every bus, node, 6clc and cell name taken from the recording must pass
    :func:`plain_name`, so no file is written outside ``workdir``; ``source`` (the run file)
    is named in a refusal.

    Raises
    ------
    RecordingError
        The metadata lacks the rig or a DBC or calibration record, or names something that is
        not a name.
    """
    try:
        data: Any = parse_yaml(Path("(recorded rig)"), _record_text(meta, "rig", "yaml"))
    except ConfigError as exc:
        raise RecordingError(f"the run's recorded rig is unreadable: {exc}") from None
    data = _mapping(data, "top-level")
    data.pop("simulation", None)
    base = Path(workdir)
    _write_buses(meta, data, base, source)
    loadcells = _mapping(data.get("loadcells"), "loadcells")
    cal_dir = calibration_dir
    if cal_dir is None:
        cal_dir = base / "calibration"
        cal_dir.mkdir()
        _write_calibrations(meta, loadcells, cal_dir, source)
    for name, lc in loadcells.items():
        if "matrix" in lc:  # a fitted 6clc matrix: the one recorded, not today's file
            plain_name(name, source=source, key="rig (loadcells)")
            _write_inside(base, f"matrix-{name}.yaml", _record_text(meta, f"matrix/{name}", "yaml"))
            lc["matrix"] = f"matrix-{name}.yaml"
    rig_path = base / "rig.yaml"
    _write_inside(base, "rig.yaml", yaml.safe_dump(data))
    try:
        return parse_rig(rig_path, data, cal_dir)
    except ConfigError as exc:
        raise RecordingError(f"the run's recorded rig is refused: {exc}") from None
