"""Batch receive from a SocketCAN raw socket straight into frame arrays, without python-can.

python-can's ``SocketcanBus.recv`` builds one ``can.Message`` per frame (a Python object, a
``struct.unpack``, a dozen attribute writes) and rigdaq then copies every Message into the arrays
of a :class:`~rigdaq.canmodel.frames.Frames` block. :class:`RawCanReader` reads the kernel's
``struct can_frame`` / ``struct canfd_frame`` (linux/can.h, 16 / 72 bytes) of many frames per
wakeup into one preallocated buffer, one slot of 72 bytes a frame (one ``recvmmsg`` call for the
whole batch, or a non-blocking ``recvmsg_into`` loop where the C library lacks it), and
:func:`parse_frames` turns the whole buffer into a Frames block with numpy. The frames
are identical to those python-can would give (id, extended/remote/error/FD/BRS/ESI flags, dlc,
data, the kernel's ``SO_TIMESTAMPNS`` receive time as float seconds); the tests check that frame
by frame against python-can on vcan0 and against python-can's own ``dissect_can_frame``.

The socket is opened as python-can opens it (error frames on, local loopback on, own frames
off, CAN FD frames where the bus is FD) and adds ``SO_RXQ_OVFL``: each frame then carries the
socket's total drop count, which the acquisition reports as the kernel-drop cause of link health.
Sending, and every interface other than ``socketcan``, stay with python-can.
"""

from __future__ import annotations

import ctypes
import errno
import os
import select
import socket
import sys
from collections.abc import Callable
from types import TracebackType
from typing import cast

import numpy as np
from numpy.typing import NDArray

from rigdaq.canmodel.frames import Frames

__all__ = [
    "CANFD_MTU",
    "CAN_MTU",
    "RawCanReader",
    "parse_frames",
]

#: Bytes of a classic ``struct can_frame`` and of a ``struct canfd_frame`` (linux/can.h).
CAN_MTU = 16
CANFD_MTU = 72
_CAN_EFF_FLAG = 0x80000000
_CAN_RTR_FLAG = 0x40000000
_CAN_ERR_FLAG = 0x20000000
_CAN_EFF_MASK = 0x1FFFFFFF
_CAN_SFF_MASK = 0x7FF
_CAN_ERR_MASK = 0x1FFFFFFF
_CANFD_BRS = 0x01
_CANFD_ESI = 0x02
_SOL_CAN_RAW = 101  # SOL_CAN_BASE + CAN_RAW
_CAN_RAW_ERR_FILTER = 2
_CAN_RAW_FD_FRAMES = 5
_SO_TIMESTAMPNS = 35
_SO_RXQ_OVFL = 40  # not in Python's socket module
#: Ancillary bytes per frame: CMSG_SPACE(timespec) + CMSG_SPACE(u32) on 64-bit Linux, rounded up.
_ANC_SIZE = 64
#: The data length a ``len`` byte stands for: the next valid CAN FD length (python-can's rule).
_FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
_LEN_TABLE = np.array(
    [min((n for n in _FD_LENGTHS if n >= v), default=64) for v in range(256)], np.uint8
)


def parse_frames(
    slots: NDArray[np.uint8],
    lengths: NDArray[np.integer],
    stamps: NDArray[np.int64],
    width: int = 8,
) -> Frames:
    """The frames of a receive buffer as a Frames block (no python-can objects).

    Parameters
    ----------
    slots : (n, 72) uint8
        One received frame per row: a ``struct can_frame`` (its first 16 bytes) or a
        ``struct canfd_frame``, in the host's byte order.
    lengths : (n,) int
        Bytes the socket returned for each row: 16 (classic) or 72 (CAN FD).
    stamps : (n, 2) int64
        Each frame's ``struct timespec`` (seconds, nanoseconds) from ``SO_TIMESTAMPNS``.
    width : int
        The bus's data width (8 classic, 64 FD); a block holding a longer frame is 64 wide
        (the decoder counts such frames, never decodes them).

    Notes
    -----
    The same rules as python-can's ``dissect_can_frame`` and ``capture_message``: FD means a
    72-byte read (the ``flags`` byte is ignored on classic frames), a length byte that is no
    CAN FD length is rounded up to the next one, a classic 8-byte frame whose ``len8_dlc`` is
    9..15 reports that as its dlc, remote frames carry no data, an error frame's dlc is at most
    the bytes it holds (its DLC field is no length: the rule of ``Frames.from_messages`` for
    every reader), and the id is masked to 29 bits (extended) or 11 bits (standard, error
    frames too). Timestamp ``t_ns`` = sec * 1e9 + nsec,
    exact (python-can's float seconds keep about 0.2 us of it).
    """
    n = int(lengths.shape[0])
    head = np.ascontiguousarray(slots[:n, :8])
    can_id = head[:, :4].copy().view("=u4")[:, 0]
    is_fd = np.asarray(lengths[:n]) == CANFD_MTU
    flags = np.where(is_fd, head[:, 5], 0)
    extended = (can_id & _CAN_EFF_FLAG) != 0
    remote = (can_id & _CAN_RTR_FLAG) != 0
    error = (can_id & _CAN_ERR_FLAG) != 0
    dlc, whole = _lengths(head, is_fd, remote, error)
    ts = stamps[:n]
    ident = np.where(extended, can_id & _CAN_EFF_MASK, can_id & _CAN_SFF_MASK)
    return Frames.from_arrays(
        ts[:, 0] * 1_000_000_000 + ts[:, 1],  # exact kernel ns (a float second keeps ~0.2 us)
        ident.astype(np.uint32),
        dlc.astype(np.uint8),
        _data(slots, whole, dlc, width),
        extended=extended,
        remote=remote,
        error=error,
        fd=is_fd,
        brs=(flags & _CANFD_BRS) != 0,
        esi=(flags & _CANFD_ESI) != 0,
    )


def _lengths(
    head: NDArray[np.uint8],
    is_fd: NDArray[np.bool_],
    remote: NDArray[np.bool_],
    error: NDArray[np.bool_],
) -> tuple[NDArray[np.integer], NDArray[np.integer]]:
    """(dlc, bytes held) of each frame from the first 8 bytes of its slot: the dlc as
    python-can reports it, and the data bytes the frame carries (none for a remote frame)."""
    data_len = _LEN_TABLE[head[:, 4]]
    len8 = head[:, 7]
    dlc = np.where(~is_fd & (data_len == 8) & (len8 > 8) & (len8 <= 15), len8, data_len)
    avail = np.where(is_fd, CANFD_MTU - 8, CAN_MTU - 8)
    whole = np.where(remote, 0, np.minimum(data_len, avail))
    dlc = np.where(error, np.minimum(dlc, whole), dlc)  # no length: Frames.from_messages's rule
    return dlc, whole


def _data(
    slots: NDArray[np.uint8], whole: NDArray[np.integer], dlc: NDArray[np.integer], width: int
) -> NDArray[np.uint8]:
    """The data bytes of each frame, ``width`` wide (64 where a frame is longer), zero after
    the bytes it holds."""
    n = int(whole.shape[0])
    if n and int(np.maximum(whole, dlc).max()) > width:
        width = CANFD_MTU - 8  # a longer frame is kept whole, as Frames.from_messages keeps it
    keep = np.minimum(whole, width)
    cols = min(width, CANFD_MTU - 8)
    data = np.zeros((n, width), np.uint8)
    data[:, :cols] = slots[:n, 8 : 8 + cols]
    data[np.arange(width)[None, :] >= keep[:, None]] = 0
    return data


class _IoVec(ctypes.Structure):
    _fields_ = (("iov_base", ctypes.c_void_p), ("iov_len", ctypes.c_size_t))


class _MsgHdr(ctypes.Structure):
    _fields_ = (
        ("msg_name", ctypes.c_void_p),
        ("msg_namelen", ctypes.c_uint32),
        ("msg_iov", ctypes.c_void_p),
        ("msg_iovlen", ctypes.c_size_t),
        ("msg_control", ctypes.c_void_p),
        ("msg_controllen", ctypes.c_size_t),
        ("msg_flags", ctypes.c_int),
    )


class _MMsgHdr(ctypes.Structure):
    _fields_ = (("msg_hdr", _MsgHdr), ("msg_len", ctypes.c_uint))


def _libc_recvmmsg() -> Callable[..., int] | None:
    """glibc's / musl's ``recvmmsg`` (Linux >= 2.6.33), or None where the C library lacks it."""
    try:
        func = ctypes.CDLL(None, use_errno=True).recvmmsg
    except (OSError, AttributeError):
        return None
    func.argtypes = (
        ctypes.c_int,
        ctypes.POINTER(_MMsgHdr),
        ctypes.c_uint,
        ctypes.c_int,
        ctypes.c_void_p,
    )
    func.restype = ctypes.c_int
    return cast("Callable[..., int]", func)


_RECVMMSG = _libc_recvmmsg()
#: ``struct timespec`` as numpy reads it (two C longs), and where cmsg headers put things.
_LONG = np.dtype(f"=i{ctypes.sizeof(ctypes.c_long)}")
_CMSG_HDR = socket.CMSG_LEN(0)
_CMSG_TYPE = ctypes.sizeof(ctypes.c_size_t) + 4  # after cmsg_len (size_t) and cmsg_level (int)
_CMSG_SECOND = socket.CMSG_SPACE(2 * _LONG.itemsize)
_METHODS = ("recvmmsg", "recvmsg")


class RawCanReader:
    """Many frames per wakeup from a CAN_RAW socket into Frames blocks.

    Parameters
    ----------
    sock : socket.socket
        A bound datagram socket delivering ``struct can_frame``/``canfd_frame`` records with
        ``SO_TIMESTAMPNS`` on (:meth:`open` makes one for a SocketCAN channel).
    width : int
        Data bytes per frame in the blocks (8, or 64 for CAN FD).
    batch : int
        Frames read at most per :meth:`recv_block` (the preallocated buffer's slots).
    method : str
        ``recvmmsg``: one system call (the C library's, through ctypes) reads up to ``batch``
        frames with their ancillary data into preallocated buffers; ``recvmsg``: a Python loop
        of non-blocking ``socket.recvmsg_into`` calls, one a frame, into the same buffers;
        ``auto`` (default): recvmmsg where the C library has it.

    Notes
    -----
    :meth:`recv_block` waits up to ``timeout`` for the first frame, then reads without
    blocking until the socket is empty or ``batch`` frames are in. ``drops`` is the socket's
    total drop count as the kernel last reported it with a frame (``SO_RXQ_OVFL``; 0 until a
    frame after a drop arrives). The attribute ``socket`` is the socket itself, so rigdaq's
    socket tuning (:func:`~rigdaq.bus.open.tune_socket`) applies to it as to a python-can bus.
    """

    def __init__(
        self, sock: socket.socket, *, width: int = 8, batch: int = 512, method: str = "auto"
    ) -> None:
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        if method == "auto":
            method = "recvmmsg" if _RECVMMSG is not None else "recvmsg"
        if method not in _METHODS or (method == "recvmmsg" and _RECVMMSG is None):
            raise ValueError(f"method must be one of auto, {', '.join(_METHODS)}, got {method!r}")
        self.socket = sock
        self.width, self.batch, self.method = width, batch, method
        self.drops = 0
        sock.setblocking(False)
        self._buf = (ctypes.c_ubyte * (batch * CANFD_MTU))()
        self._ctrl = (ctypes.c_ubyte * (batch * _ANC_SIZE))()
        self._frames = np.frombuffer(memoryview(self._buf), np.uint8).reshape(batch, CANFD_MTU)
        self._anc = np.frombuffer(memoryview(self._ctrl), np.uint8).reshape(batch, _ANC_SIZE)
        self._lengths = np.zeros(batch, np.int64)
        self._poll = select.poll()
        self._poll.register(sock, select.POLLIN)
        self._pending: OSError | None = None
        if method == "recvmmsg":
            self._init_mmsg()
            self._read = self._read_mmsg
        else:
            view = memoryview(self._buf).cast("B")
            self._slots = [[view[i * CANFD_MTU : (i + 1) * CANFD_MTU]] for i in range(batch)]
            self._stamps = bytearray(batch * 2 * _LONG.itemsize)
            self._stamp_view = memoryview(self._stamps)
            self._stamped = 0
            self._read = self._read_msg

    def _init_mmsg(self) -> None:
        n = self.batch
        self._iov = (_IoVec * n)()
        self._hdrs = (_MMsgHdr * n)()
        base, ctrl, iov = (ctypes.addressof(x) for x in (self._buf, self._ctrl, self._iov))
        for i in range(n):
            self._iov[i].iov_base = base + i * CANFD_MTU
            self._iov[i].iov_len = CANFD_MTU
            h = self._hdrs[i].msg_hdr
            h.msg_iov = iov + i * ctypes.sizeof(_IoVec)
            h.msg_iovlen = 1
            h.msg_control = ctrl + i * _ANC_SIZE
            h.msg_controllen = _ANC_SIZE
        self._template = bytes(self._hdrs)  # the kernel rewrites msg_controllen and msg_len
        raw = np.frombuffer(memoryview(self._hdrs), np.uint8).reshape(n, ctypes.sizeof(_MMsgHdr))
        off = _MMsgHdr.msg_len.offset
        self._msg_len = raw[:, off : off + 4]
        off = _MMsgHdr.msg_hdr.offset + _MsgHdr.msg_controllen.offset
        self._ctrl_len = raw[:, off : off + ctypes.sizeof(ctypes.c_size_t)]

    @classmethod
    def open(
        cls, channel: str, *, fd: bool = False, batch: int = 512, method: str = "auto"
    ) -> RawCanReader:
        """A reader on SocketCAN interface ``channel``, its socket set up as python-can's.

        Raises OSError where the kernel has no AF_CAN or no such interface.
        """
        sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        try:
            sock.setsockopt(_SOL_CAN_RAW, _CAN_RAW_ERR_FILTER, _CAN_ERR_MASK)
            if fd:
                sock.setsockopt(_SOL_CAN_RAW, _CAN_RAW_FD_FRAMES, 1)
            sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
            sock.setsockopt(socket.SOL_SOCKET, _SO_RXQ_OVFL, 1)
            sock.bind((channel,))
        except OSError:
            sock.close()
            raise
        return cls(sock, width=64 if fd else 8, batch=batch, method=method)

    def _read_msg(self) -> int:
        """Read waiting frames one ``recvmsg_into`` each, without blocking; how many."""
        recv = self.socket.recvmsg_into
        slots, stamps, lengths = self._slots, self._stamp_view, self._lengths
        size_ts = 2 * _LONG.itemsize
        n = stamped = 0
        try:
            while n < self.batch:
                size, anc, _, _ = recv(slots[n], _ANC_SIZE)
                lengths[n] = size
                for level, kind, value in anc:
                    if kind == _SO_TIMESTAMPNS and level == socket.SOL_SOCKET:
                        stamps[n * size_ts : (n + 1) * size_ts] = value
                        stamped += 1
                    elif kind == _SO_RXQ_OVFL and level == socket.SOL_SOCKET:
                        self.drops = int.from_bytes(value[:4], sys.byteorder)
                n += 1
        except BlockingIOError:
            pass
        except OSError as exc:
            if not n:
                raise
            self._pending = exc
        self._stamped = stamped
        return n

    def _stamps_msg(self, n: int) -> NDArray[np.int64] | None:
        if self._stamped != n:
            return None
        return np.frombuffer(self._stamps, _LONG, 2 * n).reshape(n, 2).astype(np.int64)

    def _stamps_mmsg(self, n: int) -> NDArray[np.int64] | None:
        kind = self._anc[:n, _CMSG_TYPE : _CMSG_TYPE + 4].copy().view("=i4")[:, 0]
        if (kind != _SO_TIMESTAMPNS).any():
            return None
        ts = self._anc[:n, _CMSG_HDR : _CMSG_HDR + 2 * _LONG.itemsize].copy().view(_LONG)
        return ts.astype(np.int64)

    def _read_mmsg(self) -> int:
        """Read waiting frames with one ``recvmmsg`` call, without blocking; how many."""
        assert _RECVMMSG is not None
        ctypes.memmove(self._hdrs, self._template, len(self._template))
        while True:
            n = _RECVMMSG(self.socket.fileno(), self._hdrs, self.batch, socket.MSG_DONTWAIT, None)
            if n >= 0:
                break
            err = ctypes.get_errno()
            if err in (errno.EAGAIN, errno.EWOULDBLOCK):
                return 0
            if err != errno.EINTR:
                raise OSError(err, os.strerror(err))
        self._lengths[:n] = self._msg_len[:n].copy().view("=u4")[:, 0]
        ctrl_len = self._ctrl_len[:n].copy().view(f"=u{self._ctrl_len.shape[1]}")[:, 0]
        second = self._anc[:n, _CMSG_SECOND + _CMSG_TYPE : _CMSG_SECOND + _CMSG_TYPE + 4]
        has_drops = (ctrl_len > _CMSG_SECOND) & (second.copy().view("=i4")[:, 0] == _SO_RXQ_OVFL)
        if has_drops.any():
            at = _CMSG_SECOND + _CMSG_HDR
            counts = self._anc[:n, at : at + 4].copy().view("=u4")[:, 0]
            self.drops = max(self.drops, int(counts[has_drops].max()))
        return n

    def recv_block(self, timeout: float | None = None) -> Frames | None:
        """The frames waiting (at most ``batch``), after waiting up to ``timeout`` [s] for one.

        Returns None when none arrived in time. A socket error is raised once the frames read
        before it have been returned.

        Raises
        ------
        OSError
            The socket failed (the interface went down, the socket was closed).
        ValueError
            A frame came without its kernel timestamp (``SO_TIMESTAMPNS`` is off).
        """
        if self._pending is not None:
            exc, self._pending = self._pending, None
            raise exc
        n = self._read()
        if not n:
            wait_ms = None if timeout is None else max(0, int(timeout * 1000))
            if not self._poll.poll(wait_ms):
                return None
            n = self._read()
            if not n:
                return None
        ts = self._stamps_mmsg(n) if self.method == "recvmmsg" else self._stamps_msg(n)
        if ts is None:
            raise ValueError("CAN frame without a kernel timestamp (SO_TIMESTAMPNS off)")
        return parse_frames(self._frames, self._lengths[:n], ts, self.width)

    def shutdown(self) -> None:
        """Close the socket (idempotent)."""
        self.socket.close()

    def __enter__(self) -> RawCanReader:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.shutdown()
