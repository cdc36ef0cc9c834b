"""Run metadata records: the exact rig, DBC, calibrations, sequence, signals and software.

Each record is a name and a {key: text} map, stored as MCAP metadata records and under
``/meta`` in the HDF5 file; file contents are embedded whole with their sha256 so a run can be
re-processed (and audited) without the original files.
"""

from __future__ import annotations

import hashlib
import platform
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from rigdaq import __version__
from rigdaq.config import Rig
from rigdaq.config.rig import parse_rig
from rigdaq.errors import RecordingError

__all__ = ["Metadata", "rebuild_rig", "run_metadata", "sha256_text"]

Metadata = dict[str, dict[str, str]]


def sha256_text(text: str | bytes) -> str:
    """``sha256:<hex>`` of a text's UTF-8 bytes (the format of ``rigdaq.config`` hashes)."""
    data = text.encode() if isinstance(text, str) else text
    return "sha256:" + hashlib.sha256(data).hexdigest()


def _file_record(path: Path, key: str = "text") -> dict[str, str]:
    text = path.read_text()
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
    ``calibration/<cell>`` (yaml + sha256), ``matrix/<6clc>`` (a fitted 6clc matrix the rig
    uses, yaml + sha256), ``sequence`` and ``signals`` (yaml text, if
    given as text or a path), ``software`` (versions), then ``extra`` as given.
    """
    out: Metadata = {
        "run": {"id": run_id, "start_ns": str(start_ns)},
        "rig": {"name": rig.name, **_file_record(rig.path, "yaml"), "sha256": rig.sha256},
    }
    for b in rig.can.buses:
        out[f"dbc/{b.name}"] = _file_record(b.dbc)
    for cell, cal in sorted(rig.calibrations.items()):
        out[f"calibration/{cell}"] = {**_file_record(cal.path, "yaml"), "sha256": cal.sha256}
    for lc in rig.loadcells:
        if lc.matrix_path is not None:
            out[f"matrix/{lc.name}"] = _file_record(lc.matrix_path, "yaml")
    for name, src in (("sequence", sequence), ("signals", signals)):
        if src is None:
            continue
        if isinstance(src, Path):
            out[name] = _file_record(src, "yaml")
        else:
            out[name] = {"path": "", "sha256": sha256_text(src), "yaml": src}
    out["software"] = _software()
    for k, v in (extra or {}).items():
        out[k] = dict(v)
    return out


def rebuild_rig(
    meta: Mapping[str, Mapping[str, str]], workdir: Path, calibration_dir: Path | None = None
) -> Rig:
    """The rig a run was recorded with, from its embedded metadata.

    The rig YAML, its DBC files and (unless ``calibration_dir`` is given) its calibrations are
    written under ``workdir`` (which must outlive the returned rig: its DBC paths point there)
    and loaded from there; the virtual-rig simulation file is not needed and dropped.

    Raises
    ------
    RecordingError
        The metadata lacks the rig or a DBC or calibration record.
    """
    if "rig" not in meta:
        raise RecordingError("the run's metadata has no rig record")
    data: Any = yaml.safe_load(meta["rig"]["yaml"])
    data.pop("simulation", None)
    base = Path(workdir)
    for name, bus in data.get("can", {}).get("buses", {}).items():
        rec = meta.get(f"dbc/{name}")
        if rec is None:
            raise RecordingError(f"the run's metadata has no dbc/{name} record")
        (base / f"{name}.dbc").write_text(rec["text"])
        bus["dbc"] = f"{name}.dbc"
    cal_dir = calibration_dir
    if cal_dir is None:
        cal_dir = base / "calibration"
        cal_dir.mkdir(exist_ok=True)
        for key, rec in meta.items():
            if key.startswith("calibration/"):
                (cal_dir / f"{key.split('/', 1)[1]}.yaml").write_text(rec["yaml"])
    for name, lc in data.get("loadcells", {}).items():
        if "matrix" in lc:  # a fitted 6clc matrix: the one recorded, not today's file
            rec = meta.get(f"matrix/{name}")
            if rec is None:
                raise RecordingError(f"the run's metadata has no matrix/{name} record")
            (base / f"matrix-{name}.yaml").write_text(rec["yaml"])
            lc["matrix"] = f"matrix-{name}.yaml"
    rig_path = base / "rig.yaml"
    rig_path.write_text(yaml.safe_dump(data))
    return parse_rig(rig_path, data, cal_dir)
