"""HDF5 run files: the documented layout, streaming append, gzip+shuffle, embedded metadata.

Layout (every dataset has a ``units`` attribute; ``docs/recording.md`` has the table):

======================== ============ ======= =====  ==============================================
path                     shape        dtype   unit   content
======================== ============ ======= =====  ==============================================
/time                    (n,)         f8      s      (sample - first sample) / sample rate
/sample                  (n,)         i8      1      unwrapped sample counter
/complete                (n,)         u1      1      1 where every device frame of the sample came
/displacement            (n,)         f8      m      actuator displacement
/actuator_force          (n,)         f8      N      spring force, the actuator's load cell
/loadcell_spring_force   (n,)         f8      N      spring force, the 6clcs: -(FzF + FzR)
/cells/<L>/force         (n,)         f8      N      tared cell force (Eq A.1)
/cells/<L>/force_raw     (n,)         f8      N      un-zeroed cell force
/cells/<L>/ratio         (n,)         f8      V/V    bridge ratio as received
/loads/<6clc>            (n, 6)       f8      N,N.m  Fx, Fy, Fz, Mx, My, Mz (Eq A.5), tared
/hangers                 (n, 4)       f8      N      FxF, FzF, FxR, FzR (measured, 6clc loads)
/steps                   (k,)         compound       index, name, type, status, start/end [s, ns]
/tare                    (j,)         compound       sample window, applies_from, offsets [N]
/zero_drift              (k,)         compound N     per signal: raw force at rest after - before
/link_health             group        attrs          loss counts; ``json`` the whole record
/meta/<record>           group        attrs          rig, dbc, calibrations (text + sha256), ...
======================== ============ ======= =====  ==============================================

Datasets are chunked along time (``chunk_rows``), gzip-compressed with the shuffle filter (not
lzf: ``h5dump`` without a plugin shows lzf data as empty), resizable; rows are buffered up to one
chunk, so memory stays bounded however long the run. The writer computes nothing: every value
comes converted (``rigdaq.bus.pipeline.ConvertedBlock``). Files written before
``/loadcell_spring_force`` was named so hold it as ``/spring_force``;
:func:`rigdaq.record.hdf5_read.read_dataset` reads either.
"""

from __future__ import annotations

import errno
import importlib
import json
import os
import zlib
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from rigdaq.analysis.suspension import HANGER_COLUMNS
from rigdaq.bus.align import SampleBlock
from rigdaq.bus.pipeline import ConvertedBlock
from rigdaq.errors import RecordingError
from rigdaq.loadcell.sixaxis import LOAD_ORDER


def _load_deflate() -> Any:
    """ISA-L's zlib (``isal`` package: the same zlib stream, 10x faster here), else zlib."""
    try:
        return importlib.import_module("isal.isal_zlib")
    except ImportError:
        return zlib


_deflate = _load_deflate()

__all__ = ["HANGER_COLUMNS", "RunFile"]

LOAD_UNITS = ("N", "N", "N", "N.m", "N.m", "N.m")
_ATTR_MAX = 4096  # longer metadata values become string datasets (attributes stay small)
_STR = h5py.string_dtype()


def _series(n_cols: int | None) -> tuple[int, ...]:
    return () if n_cols is None else (n_cols,)


class RunFile:
    """Write an HDF5 run file block by block.

    Parameters
    ----------
    path : path
        File to create (must not exist).
    cells : sequence of str
        Cell names in the converter's order.
    loadcells : sequence of str
        6clc names (``front``, ``rear``).
    sample_rate : float
        [Hz] the sample clock.
    metadata : mapping
        Records name -> {key: text} for ``/meta``.
    chunk_rows : int
        Rows per chunk (and per write).
    gzip_level : int
        gzip level 1-9.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        cells: Sequence[str],
        loadcells: Sequence[str] = ("front", "rear"),
        sample_rate: float,
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        chunk_rows: int = 8192,
        gzip_level: int = 1,
    ) -> None:
        self.path = Path(path)
        self.cells = tuple(cells)
        self.loadcells = tuple(loadcells)
        self.sample_rate = float(sample_rate)
        self.chunk_rows = chunk_rows
        self.gzip_level = gzip_level
        if self.path.exists():
            raise RecordingError(f"{self.path} exists: run files are never overwritten")
        try:
            self.f = h5py.File(self.path, "x", track_order=True, rdcc_nbytes=0)
        except OSError as exc:
            raise RecordingError(f"cannot create {self.path}: {exc}") from exc
        self.rows = 0
        self.first_sample: int | None = None
        self._buf: dict[str, list[NDArray[Any]]] = {}
        self._blocks: list[tuple[SampleBlock, ConvertedBlock]] = []
        self._buffered = 0
        self._dsets: dict[str, h5py.Dataset] = {}
        self._pool = ThreadPoolExecutor(max_workers=min(4, os.cpu_count() or 1))
        self._pending: list[tuple[str, int, Future[bytes]]] = []
        try:
            self._layout()
            self._write_meta(metadata or {})
        except (OSError, ValueError) as exc:
            self.f.close()
            self._pool.shutdown()
            raise RecordingError(f"cannot write {self.path}: {exc}") from exc

    # --- layout
    def _dataset(self, name: str, dtype: Any, unit: str, doc: str, cols: int | None = None) -> None:
        shape = (0, *_series(cols))
        d = self.f.create_dataset(
            name,
            shape=shape,
            maxshape=(None, *_series(cols)),
            dtype=dtype,
            chunks=(self.chunk_rows, *_series(cols)),
            compression="gzip",
            compression_opts=self.gzip_level,
            shuffle=True,
        )
        d.attrs["units"] = unit
        d.attrs["description"] = doc
        self._dsets[name] = d

    def _layout(self) -> None:
        f = self.f
        f.attrs["rigdaq_layout"] = "run/1"
        f.attrs["sample_rate"] = self.sample_rate
        f.attrs["cells"] = ",".join(self.cells)
        self._dataset("time", "f8", "s", "(sample - first sample) / sample_rate")
        f["time"].attrs["sample_rate"] = self.sample_rate
        self._dataset("sample", "i8", "1", "unwrapped sample counter")
        self._dataset("complete", "u1", "1", "1 where every device frame of the sample arrived")
        self._dataset("displacement", "f8", "m", "actuator displacement")
        self._dataset("actuator_force", "f8", "N", "spring force, the actuator's load cell")
        self._dataset(
            "loadcell_spring_force", "f8", "N", "spring force, the 6clcs: -(FzF + FzR) (Eq 4.1+4.2)"
        )
        for c in self.cells:
            self._dataset(f"cells/{c}/force", "f8", "N", "tared cell force (Eq A.1)")
            self._dataset(f"cells/{c}/force_raw", "f8", "N", "un-zeroed cell force")
            self._dataset(f"cells/{c}/ratio", "f8", "V/V", "bridge ratio Vo/Vex")
        for lc in self.loadcells:
            name = f"loads/{lc}"
            self._dataset(name, "f8", ",".join(LOAD_UNITS), "Eq A.5 from the tared forces", 6)
            f[name].attrs["columns"] = ",".join(LOAD_ORDER)
        self._dataset("hangers", "f8", "N", "measured hanger forces (6clc loads)", 4)
        f["hangers"].attrs["columns"] = ",".join(HANGER_COLUMNS)

    def _write_meta(self, metadata: Mapping[str, Mapping[str, str]]) -> None:
        meta = self.f.require_group("meta")
        for name, rec in metadata.items():
            g = meta.require_group(name)
            for k, v in rec.items():
                if len(v) > _ATTR_MAX:
                    g.create_dataset(k, data=v, dtype=_STR)
                else:
                    g.attrs[k] = v

    # --- rows
    def _columns(
        self, blocks: Sequence[tuple[SampleBlock, ConvertedBlock]]
    ) -> dict[str, NDArray[Any]]:
        """The dataset rows of buffered blocks, built once per chunk (not per block)."""
        samples = [s for s, _ in blocks]
        conv = [c for _, c in blocks]
        sample = np.concatenate([s.sample for s in samples])
        force = np.concatenate([c.force for c in conv])
        force_raw = np.concatenate([c.force_raw for c in conv])
        ratio = np.concatenate([c.ratio for c in conv])
        loads = {lc: np.concatenate([c.loads[lc] for c in conv]) for lc in self.loadcells}
        cols: dict[str, NDArray[Any]] = {
            "time": (sample - (self.first_sample or 0)) / self.sample_rate,
            "sample": sample,
            "complete": np.concatenate([s.complete for s in samples]).astype(np.uint8),
            "displacement": np.concatenate([c.displacement for c in conv]),
            "actuator_force": np.concatenate([c.actuator_force for c in conv]),
            "hangers": np.concatenate([c.hangers for c in conv]),
            "loadcell_spring_force": np.concatenate([c.loadcell_spring_force for c in conv]),
        }
        for i, c in enumerate(conv[0].cells):
            cols[f"cells/{c}/force"] = force[:, i]
            cols[f"cells/{c}/force_raw"] = force_raw[:, i]
            cols[f"cells/{c}/ratio"] = ratio[:, i]
        for lc in self.loadcells:
            cols[f"loads/{lc}"] = loads[lc]
        return cols

    def append(self, samples: SampleBlock, converted: ConvertedBlock) -> None:
        """Buffer one block of samples with their conversion; write whole chunks."""
        if len(samples) != len(converted):
            raise RecordingError(f"{len(samples)} samples but {len(converted)} converted rows")
        if len(samples) == 0:
            return
        if self.first_sample is None:
            self.first_sample = int(samples.sample[0])
            self.f["time"].attrs["start_sample"] = self.first_sample
            self.f["time"].attrs["start_arrival_ns"] = int(np.rint(samples.arrival[0] * 1e9))
        self._blocks.append((samples, converted))
        self._buffered += len(samples)
        if self._buffered >= self.chunk_rows:
            self._write_buffer()

    def _write_buffer(self, final: bool = False) -> None:
        """Write every whole chunk buffered (and, if ``final``, the last partial one).

        Chunks are shuffled and deflated here, in a thread pool (zlib releases the GIL), and
        written with ``write_direct_chunk``: the bytes are exactly what HDF5's own shuffle and
        deflate filters (declared on every dataset) would store, so any HDF5 reader decodes
        them, and compression no longer runs one dataset at a time.
        """
        n = self._buffered
        whole = n - n % self.chunk_rows
        take = n if final else whole
        if take == 0:
            return
        if self._blocks:
            for k, v in self._columns(self._blocks).items():
                self._buf.setdefault(k, []).append(v)
            self._blocks = []
        cols = {k: np.concatenate(parts) for k, parts in self._buf.items()}
        self._drain()
        try:
            for k in cols:
                self._dsets[k].resize(self.rows + take, axis=0)
        except (OSError, RuntimeError) as exc:
            raise self._error(exc) from exc
        for k, arr in cols.items():
            for r0 in range(0, take, self.chunk_rows):
                chunk = arr[r0 : r0 + self.chunk_rows]
                self._pending.append((k, self.rows + r0, self._pool.submit(self._pack, chunk)))
        self.rows += take
        self._buf = {k: [v[take:]] for k, v in cols.items()} if take < n else {}
        self._buffered = n - take
        if final:
            self._drain()

    def _drain(self) -> None:
        """Write the chunks compressed so far (compression overlaps the next block's work)."""
        pending, self._pending = self._pending, []
        try:
            for k, row, fut in pending:
                d = self._dsets[k]
                d.id.write_direct_chunk((row,) + (0,) * (d.ndim - 1), fut.result())
        except (OSError, RuntimeError) as exc:
            raise self._error(exc) from exc

    def _pack(self, rows: NDArray[Any]) -> bytes:
        """One chunk's stored bytes: padded to ``chunk_rows``, shuffled, deflated (zlib)."""
        if rows.shape[0] < self.chunk_rows:
            pad = np.zeros((self.chunk_rows, *rows.shape[1:]), rows.dtype)
            pad[: rows.shape[0]] = rows
            rows = pad
        raw = np.ascontiguousarray(rows)
        size = raw.dtype.itemsize
        shuffled = raw.view(np.uint8).reshape(-1, size).T.tobytes() if size > 1 else raw.tobytes()
        return _deflate.compress(shuffled, self.gzip_level)

    def flush(self) -> None:
        """Write buffered whole chunks and flush HDF5's buffers to the OS."""
        self._write_buffer()
        self._drain()
        self.f.flush()

    # --- tables written at the end
    def _steps(self, events: Sequence[Mapping[str, Any]]) -> None:
        from rigdaq.record.run import _steps

        steps, _ = _steps([dict(e) for e in events])
        t0 = int(self.f["time"].attrs.get("start_arrival_ns", 0))
        dt = np.dtype(
            [
                ("index", "i4"),
                ("name", _STR),
                ("type", _STR),
                ("status", _STR),
                ("start", "f8"),
                ("end", "f8"),
                ("start_ns", "i8"),
                ("end_ns", "i8"),
                ("sample_start", "i8"),
                ("sample_end", "i8"),
            ]
        )
        s0 = self.first_sample or 0
        rows = np.zeros(len(steps), dt)
        for i, s in enumerate(steps):
            end = s.get("end_ns", -1)
            a, b = int(s.get("sample_start", -1)), int(s.get("sample_end", -1))
            # samples place a step on /time exactly (a stepped virtual rig runs faster than the
            # wall clock the event times follow); event times are the fallback
            if a >= 0:
                start = (a - s0) / self.sample_rate
            else:  # the first step starts with the run; others fall back on event time
                start = 0.0 if i == 0 else (s["start_ns"] - t0) / 1e9
            stop = (
                (b - s0) / self.sample_rate if b >= 0 else (end - t0) / 1e9 if end >= 0 else np.nan
            )
            rows[i] = (
                int(s.get("index", i)),
                str(s.get("name", "")),
                str(s.get("type", "")),
                str(s.get("status", "")),
                start,
                stop,
                s["start_ns"],
                end,
                a,
                b,
            )
        d = self.f.create_dataset("steps", data=rows)
        d.attrs["units"] = (
            "start, end: s on /time (from the step's first and last sample when known); "
            "*_ns: ns since Unix epoch; sample_*: sample numbers (-1 unknown)"
        )

    def _zero_drift(self, events: Sequence[Mapping[str, Any]]) -> None:
        """Zero drift per signal step: mean raw force at rest after minus before [N]."""
        drifts = [e["data"] for e in events if e["kind"] == "zero_drift"]
        n = len(self.cells)
        dt = np.dtype([("signal", _STR), ("drift", "f8", (n,)), ("max_abs", "f8")])
        rows = np.zeros(len(drifts), dt)
        for i, d in enumerate(drifts):
            rows[i] = (
                str(d["signal"]),
                [d["drift"].get(c, np.nan) for c in self.cells],
                d["max_abs"],
            )
        ds = self.f.create_dataset("zero_drift", data=rows)
        ds.attrs["units"] = "N"
        ds.attrs["cells"] = ",".join(self.cells)

    def _tare(self, tares: Sequence[Mapping[str, Any]]) -> None:
        n = len(self.cells)
        dt = np.dtype(
            [
                ("sample_start", "i8"),
                ("sample_stop", "i8"),
                ("applies_from", "i8"),
                ("offsets", "f8", (n,)),
            ]
        )
        rows = np.zeros(len(tares), dt)
        for i, t in enumerate(tares):
            rows[i] = (t["sample_start"], t["sample_stop"], t["applies_from"], t["offsets"])
        d = self.f.create_dataset("tare", data=rows)
        d.attrs["units"] = "offsets: N, in the order of the file's 'cells' attribute"

    def _link_health(self, health: Mapping[str, Any]) -> None:
        g = self.f.create_group("link_health")
        for k in ("frames_lost", "samples_lost", "samples_incomplete", "samples_complete"):
            if k in health:
                g.attrs[k] = int(health[k])
        g.create_dataset("json", data=json.dumps(health, sort_keys=True), dtype=_STR)

    def _damage(self, losses: Mapping[str, Any]) -> None:
        g = self.f.create_group("damage")
        g.attrs["frames_lost"] = int(losses.get("frames_lost", 0))
        g.attrs["seconds_lost"] = float(losses.get("seconds_lost", 0.0))
        regions = [
            [d["offset"], d["length"], d.get("start_ns") or -1, d.get("end_ns") or -1]
            for d in losses.get("damage", [])
        ]
        d = g.create_dataset("regions", data=np.array(regions, np.int64).reshape(-1, 4))
        d.attrs["columns"] = "offset, length [bytes]; start_ns, end_ns [ns] (-1: unknown)"
        g.create_dataset("json", data=json.dumps(losses, sort_keys=True), dtype=_STR)

    def close(
        self,
        *,
        events: Sequence[Mapping[str, Any]] = (),
        tares: Sequence[Mapping[str, Any]] = (),
        link_health: Mapping[str, Any] | None = None,
        losses: Mapping[str, Any] | None = None,
        fsync: bool = True,
    ) -> None:
        """Write the remaining rows, the step, tare, link-health and damage tables; close.

        ``tares``: {sample_start, sample_stop, applies_from, offsets} per tare, in order.
        ``losses``: what reading the MCAP lost (``Losses.as_dict``: frames_lost,
        seconds_lost, gaps, damage), written to ``/damage`` (absent: nothing was lost).
        """
        err: BaseException | None = None
        try:
            self._write_buffer(final=True)
            self._steps(events)
            self._zero_drift(events)
            self._tare(tares)
            self._link_health(link_health or {})
            self._damage(losses or {})
            self.f.attrs["rows"] = self.rows
            self.f.flush()
            if fsync:
                os.fsync(self.f.id.get_vfd_handle())
        except (OSError, ValueError, RuntimeError, RecordingError) as exc:
            err = exc
        finally:
            self._pool.shutdown()
            self._pending.clear()
            self._dsets.clear()
            self._buf.clear()
            self._blocks.clear()
            try:
                self.f.close()
            except (OSError, RuntimeError) as exc:
                err = err or exc
        if err is not None:
            raise self._error(err) from err

    def _error(self, exc: BaseException) -> RecordingError:
        if isinstance(exc, RecordingError):
            return exc
        text = str(exc)
        if "errno = 28" in text or getattr(exc, "errno", None) == errno.ENOSPC:
            return RecordingError(
                f"disk full writing {self.path}: the run file is derived data; "
                "re-derive it with `rigdaq process` once space is free"
            )
        return RecordingError(f"cannot write {self.path}: {text.splitlines()[0]}")
