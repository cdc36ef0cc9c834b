"""Reading HDF5 run files: damaged files, groups and texts refused with one clear line.

:func:`reading` opens a run file for a block of reads and turns whatever h5py raises into a
:class:`~rigdaq.errors.RecordingError` naming the file and what was read; :func:`read_meta`
checks every embedded text (UTF-8, its sha256); :func:`read_dataset` reads a dataset under its
current or its older name (:data:`RENAMED`). The layout is :mod:`rigdaq.record.hdf5`'s.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from rigdaq.errors import RecordingError, RigdaqError

__all__ = [
    "H5_READ_ERRORS",
    "RENAMED",
    "damaged",
    "read_dataset",
    "read_meta",
    "read_run_file",
    "reading",
]

#: Datasets renamed since files were first written: new name -> the name older files use.
RENAMED = {"loadcell_spring_force": "spring_force"}
#: What h5py (and HDF5 under it) raises reading a damaged file: a failed filter, a bad object
#: header, B-tree or heap, a length past the end; and text that is not UTF-8 once decoded.
H5_READ_ERRORS = (OSError, KeyError, ValueError, RuntimeError, TypeError, UnicodeError)


def damaged(path: str | Path, name: str, exc: BaseException | str) -> RecordingError:
    """The one-line error for a run file that cannot be read (``name``: the dataset or group;
    empty: the file itself)."""
    first = (str(exc).splitlines() or [type(exc).__name__])[0][:120]
    what = f"{path}:/{name.lstrip('/')} is damaged" if name else f"{path} is not an HDF5 run file"
    return RecordingError(
        f"{what} ({first}); `rigdaq process` rebuilds the run file from the run's MCAP"
    )


@contextmanager
def reading(path: str | Path, what: str = "") -> Iterator[h5py.File]:
    """The HDF5 file ``path`` open read-only, for the block's reads.

    Whatever h5py raises while the file is opened or read in the block (a damaged file, a
    damaged group, text that is not UTF-8) is a RecordingError naming the file and ``what``
    was being read (:func:`damaged`); rigdaq's own errors raised in the block (a refusal such
    as "no samples to fit" is a ValueError too) pass unchanged.
    """
    try:
        f = h5py.File(path, "r")
    except H5_READ_ERRORS as exc:
        raise damaged(path, "", exc) from None
    with f:
        try:
            yield f
        except RigdaqError:
            raise
        except H5_READ_ERRORS as exc:
            raise damaged(path, what or "(its structure)", exc) from None


def _text(path: str, name: str, value: Any) -> str:
    """A /meta text as str: UTF-8 (h5py may hand on undecodable bytes as surrogates)."""
    text = value.decode("utf-8") if isinstance(value, bytes) else str(value)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise damaged(path, name, f"text not UTF-8 at character {exc.start}") from None
    return text


def read_meta(f: h5py.File) -> dict[str, dict[str, str]]:
    """The ``/meta`` records of an open run file: record name -> {key: text}.

    Every text is UTF-8, and an embedded file whose record carries its ``sha256`` (rig, DBC,
    calibration, ...) must match it, so a damaged text is refused here, not parsed later.

    Raises
    ------
    RecordingError
        A record cannot be read, is not UTF-8 or does not match its sha256 (naming it).
    """
    path = str(f.filename)
    out: dict[str, dict[str, str]] = {}

    def visit(name: str, obj: Any) -> None:
        where = f"meta/{name}"
        try:
            if not isinstance(obj, h5py.Group):
                return
            rec = {k: _text(path, where, v) for k, v in obj.attrs.items()}
            for k, d in obj.items():
                if isinstance(d, h5py.Dataset):
                    rec[k] = _text(path, f"{where}/{k}", d.asstr()[()])
        except H5_READ_ERRORS as exc:
            raise damaged(path, where, exc) from None
        for key in ("text", "yaml"):
            want = rec.get("sha256", "")
            if key in rec and want.startswith("sha256:"):
                got = "sha256:" + hashlib.sha256(rec[key].encode()).hexdigest()
                if got != want:
                    raise damaged(path, f"{where}/{key}", "its text does not match its sha256")
        if rec:
            out[name] = rec

    if "meta" in f:
        try:
            f["meta"].visititems(visit)
        except H5_READ_ERRORS as exc:
            raise damaged(path, "meta", exc) from None
    return out


def read_dataset(f: h5py.File, name: str) -> NDArray[Any]:
    """The whole dataset ``name`` of an open run file (under its older name, :data:`RENAMED`,
    in a file written before); a damaged one is a RecordingError naming it (a failed filter, a
    broken chunk or a bad object header)."""
    try:
        if name not in f and RENAMED.get(name, name) in f:
            name = RENAMED[name]
        return np.asarray(f[name][()])
    except H5_READ_ERRORS as exc:
        raise damaged(f.filename, name, exc) from None


def read_run_file(path: str | Path) -> dict[str, NDArray[Any]]:
    """Every time-series dataset of a run file as arrays (tests and small runs only)."""
    out: dict[str, NDArray[Any]] = {}
    with h5py.File(path, "r") as f:

        def visit(name: str, obj: Any) -> None:
            if isinstance(obj, h5py.Dataset) and obj.dtype.kind != "O":
                out[name] = obj[()]

        f.visititems(visit)
    return out
