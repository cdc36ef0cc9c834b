"""MF4 bus logging read as rigdaq frame blocks with asammdf, one channel group at a time,
vectorised: ``CAN_DataFrame``, ``CAN_ErrorFrame`` and ``CAN_RemoteFrame`` channel groups, as
CANape, asammdf, python-can's ``MF4Writer``, CANedge loggers and ``rigdaq export`` write them
(:func:`rigdaq.interchange.logs.read_log` chooses this reader for ``.mf4``)."""

from __future__ import annotations

import gc
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from rigdaq.canmodel.frames import (
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    Frames,
)
from rigdaq.interchange.log_blocks import LogBlock, Reading, Skipped

__all__ = ["read_mf4"]

_KIND_FLAGS = {"CAN_DataFrame": 0, "CAN_ErrorFrame": FLAG_ERROR, "CAN_RemoteFrame": FLAG_REMOTE}


def _unfinished_check(log: Reading, groups: list[Any]) -> None:
    """Damage if an unfinalised MF4 (a CANedge's: its records run to the end of the file and
    no header counts them) holds bytes after the last record asammdf sorted (a record damaged
    or cut; asammdf stops there)."""
    with log.path.open("rb") as f:
        if f.read(8) != b"UnFinMF ":
            return
    addresses = {int(g.data_group.data_block_addr) for g in groups} - {0}
    if len(addresses) != 1:
        return
    used = 0
    for g in groups:
        cg, id_len = g.channel_group, int(g.data_group.record_id_len)
        used += int(cg.cycles_nr) * (
            id_len + int(cg.samples_byte_nr) + int(cg.invalidation_bytes_nr)
        )
        for info in (b for sd in (g.signal_data or []) if sd for b in sd):
            used += int(cg.cycles_nr) * id_len + int(info.original_size)
    unread = log.path.stat().st_size - addresses.pop() - 24 - used  # 24: the DT block header
    if unread > 0:
        log.lost("the unfinalised MF4's records stop before the end of the file", 0,
                 unread_bytes=unread)  # fmt: skip


@contextmanager
def _quiet_mdf_del() -> Iterator[None]:
    """asammdf's MDF4 that failed to open raises in its ``__del__`` (Python prints that as an
    "Exception ignored" traceback): those are dropped while the file is opened."""
    hook = sys.unraisablehook

    def drop_mdf(unraisable: Any) -> None:
        if "MDF4" not in repr(unraisable.object):
            hook(unraisable)

    sys.unraisablehook = drop_mdf
    try:
        yield
    finally:
        sys.unraisablehook = hook


def read_mf4(log: Reading, block: int) -> Iterator[LogBlock]:
    from asammdf import MDF
    from asammdf.blocks import v4_constants as v4c

    refused = None
    with Skipped(), _quiet_mdf_del():
        try:
            mdf = MDF(log.path)
            start = int(mdf.header.abs_time)
            groups: list[Any] = list(mdf.groups)
        except Exception as exc:  # asammdf's MdfException is a bare Exception
            refused = f"{type(exc).__name__}: {exc}"
        if refused is not None:
            gc.collect()  # the half-opened MDF4 goes now, its __del__ still quiet
    if refused is not None:
        log.refuse(refused)
    quiet = Skipped().__enter__()  # asammdf's log records of damaged blocks
    try:
        bus = [
            (i, g) for i, g in enumerate(groups)
            if g.channel_group.flags & v4c.FLAG_CG_BUS_EVENT
            and _KIND_FLAGS.keys() & {c.name for c in g.channels}
        ]  # fmt: skip
        if not bus:
            log.refuse(f"no CAN bus logging channel group among its {len(groups)}")
        for index, group in bus:
            cycles = int(group.channel_group.cycles_nr)
            names = {c.name for c in group.channels}
            for kind in (k for k in _KIND_FLAGS if k in names):
                got = 0
                try:
                    good, bad = _vlsd_intact(mdf, index, group)
                    for lo in range(0, good, block):
                        count = min(block, good - lo)
                        sig = mdf.get(kind, index, record_offset=lo, record_count=count, raw=True)
                        blocks = list(_mf4_blocks(kind, sig, start))
                        n = sum(len(b.frames) for b in blocks)
                        got += n
                        yield from blocks
                        if n < count:
                            break
                except Exception as exc:  # this group is damaged; the others may be intact
                    bad = f"{type(exc).__name__}: {exc}"
                if got < cycles:
                    log.lost(f"channel group {index} ({kind}): {got} of its {cycles} records read"
                             + (f" ({bad})" if bad else ""), 0)  # fmt: skip
        _unfinished_check(log, groups)
    finally:
        quiet.__exit__()
        mdf.close()
    if not log.frames_read and log.damage:
        log.refuse("; ".join(d.reason for d in log.damage))


def _vlsd_intact(mdf: Any, index: int, group: Any) -> tuple[int, str]:
    """How many of a channel group's first records have their variable-length data (a
    CANedge's ``DataBytes``) inside the data, and what is wrong with the next ("" if none).

    asammdf's C extension reads those offsets unchecked (a damaged one is a segmentation fault),
    so they are checked here first and the checked longest record handed to asammdf's cache.
    """
    from asammdf.blocks import v4_constants as v4c

    inner = getattr(mdf, "_mdf", mdf)
    good, reason = int(group.channel_group.cycles_nr), ""
    for ci, ch in enumerate(group.channels):
        if ch.channel_type != v4c.CHANNEL_TYPE_VLSD:
            continue
        offsets, *_ = inner._get_scalar(
            ch, group, index, ci, group.channel_dependencies[ci], raster=None, data=None,
            ignore_invalidation_bits=True, record_offset=0, record_count=None,
            master_is_required=False, skip_vlsd=True,
        )  # fmt: skip
        data = np.frombuffer(inner._load_signal_data(group, ci), np.uint8)
        offs = np.asarray(offsets).astype(np.uint64).astype(np.int64)[:good]
        inside = (offs >= 0) & (offs + 4 <= len(data))
        inside &= np.concatenate([[True], np.diff(offs) >= 0])
        head = np.where(inside, offs, 0)[:, None] + np.arange(4)
        sizes = np.zeros(len(offs), np.int64)
        if len(data) >= 4:
            sizes = data[np.minimum(head, len(data) - 1)].copy().view("<u4")[:, 0].astype(np.int64)
        inside &= offs + 4 + sizes <= len(data)
        ok = int(np.argmin(inside)) if not inside.all() else len(offs)
        if ok < good:
            good, reason = ok, f"{ch.name} of record {ok} lies outside its {len(data)} bytes"
        if ok:
            inner.vlsd_max_length[(index, ch.name)] = int(np.max(sizes[:ok]))
    return good, reason


def _field(samples: Any, kind: str, name: str, default: int = 0) -> np.ndarray:
    key = f"{kind}.{name}"
    if key not in (samples.dtype.names or ()):
        return np.full(samples.shape[0], default, np.int64)
    values = np.asarray(samples[key])
    if values.dtype.kind == "S":  # Dir as text ("Tx"/"Rx") in some loggers' files
        return (np.char.lower(values.astype("S2")) == b"tx").astype(np.int64)
    return values.astype(np.int64)


def _mf4_blocks(kind: str, sig: Any, start: int) -> Iterator[LogBlock]:
    s = sig.samples
    n = s.shape[0]
    length = _field(s, kind, "DataLength", -1)
    if (length < 0).all():
        length = _field(s, kind, "DLC")
    flags = np.full(n, _KIND_FLAGS[kind], np.int64)
    for name, bit in (("IDE", FLAG_EXTENDED), ("EDL", FLAG_FD), ("BRS", FLAG_BRS),
                      ("ESI", FLAG_ESI)):  # fmt: skip
        flags |= (_field(s, kind, name) != 0) * bit
    if f"{kind}.DataBytes" in (s.dtype.names or ()):
        raw = np.asarray(s[f"{kind}.DataBytes"], np.uint8).reshape(n, -1)
    else:
        raw = np.zeros((n, 0), np.uint8)
    width = 64 if raw.shape[1] > 8 or (flags & FLAG_FD).any() else 8
    data = np.zeros((n, width), np.uint8)
    data[:, : min(width, raw.shape[1])] = raw[:, :width]
    ident = _field(s, kind, "ID") & 0x1FFFFFFF
    t_ns = start + np.rint(np.asarray(sig.timestamps, np.float64) * 1e9).astype(np.int64)
    bus = _field(s, kind, "BusChannel")
    tx = _field(s, kind, "Dir")
    for b, d in np.unique(np.column_stack([bus, tx]), axis=0).tolist():
        sel = np.flatnonzero((bus == b) & (tx == d))
        frames = Frames(
            t_ns[sel],
            ident[sel].astype(np.uint32),
            flags[sel].astype(np.uint8),
            np.minimum(length[sel], width).astype(np.uint8),
            data[sel],
        )
        yield LogBlock(str(b), bool(d), frames)
