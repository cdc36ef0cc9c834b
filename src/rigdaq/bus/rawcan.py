"""Batch receive from a SocketCAN raw socket straight into frame arrays, without python-can.

python-can's ``SocketcanBus.recv`` builds one ``can.Message`` per frame (a Python object, a
``struct.unpack``, a dozen attribute writes) and rigdaq then copies every Message into the arrays
of a :class:`~rigdaq.bus.codec.FrameBlock`. :class:`RawCanReader` reads the kernel's
``struct can_frame`` / ``struct canfd_frame`` (linux/can.h, 16 / 72 bytes) of many frames per
wakeup into one preallocated buffer (a non-blocking ``recvmsg_into`` loop, one slot of 72 bytes a
frame) and :func:`parse_frames` turns the whole buffer into a FrameBlock with numpy. The frames
are identical to those python-can would give (id, extended/remote/error/FD/BRS/ESI flags, dlc,
data, the kernel's ``SO_TIMESTAMPNS`` receive time as float seconds); the tests check that frame
by frame against python-can on vcan0 and against python-can's own ``dissect_can_frame``.

The socket is opened as python-can opens it (error frames on, local loopback on, own frames
off, CAN FD frames where the bus is FD) and adds ``SO_RXQ_OVFL``: each frame then carries the
socket's total drop count, which the acquisition reports as the kernel-drop cause of link health.
Sending, and every interface other than ``socketcan``, stay with python-can.
"""

from __future__ import annotations

import select
import socket
import sys
from types import TracebackType

import numpy as np
from numpy.typing import NDArray

from rigdaq.bus.codec import FrameBlock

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
_TIMESPEC = np.dtype([("sec", "=i8"), ("nsec", "=i8")])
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
) -> FrameBlock:
    """The frames of a receive buffer as a FrameBlock (no python-can objects).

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
        Data bytes kept per frame (8 classic, 64 FD); longer frames are cut, ``dlc`` kept.

    Notes
    -----
    The same rules as python-can's ``dissect_can_frame`` and ``capture_message``: FD means a
    72-byte read (the ``flags`` byte is ignored on classic frames), a length byte that is no
    CAN FD length is rounded up to the next one, a classic 8-byte frame whose ``len8_dlc`` is
    9..15 reports that as its dlc, remote frames carry no data, and the id is masked to 29 bits
    (extended) or 11 bits (standard, error frames too). Timestamp = sec + nsec * 1e-9.
    """
    n = int(lengths.shape[0])
    head = np.ascontiguousarray(slots[:n, :8])
    can_id = head[:, :4].copy().view("=u4")[:, 0]
    is_fd = np.asarray(lengths[:n]) == CANFD_MTU
    data_len = _LEN_TABLE[head[:, 4]]
    flags = np.where(is_fd, head[:, 5], 0)
    len8 = head[:, 7]
    extended = (can_id & _CAN_EFF_FLAG) != 0
    remote = (can_id & _CAN_RTR_FLAG) != 0
    dlc = np.where(~is_fd & (data_len == 8) & (len8 > 8) & (len8 <= 15), len8, data_len)
    avail = np.where(is_fd, CANFD_MTU - 8, CAN_MTU - 8)
    keep = np.where(remote, 0, np.minimum(np.minimum(data_len, avail), width))
    cols = min(width, CANFD_MTU - 8)
    data = np.zeros((n, width), np.uint8)
    data[:, :cols] = slots[:n, 8 : 8 + cols]
    data[np.arange(width)[None, :] >= keep[:, None]] = 0
    ts = stamps[:n]
    return FrameBlock(
        timestamp=ts[:, 0].astype(np.float64) + ts[:, 1].astype(np.float64) * 1e-9,
        arbitration_id=np.where(extended, can_id & _CAN_EFF_MASK, can_id & _CAN_SFF_MASK).astype(
            np.uint32
        ),
        dlc=dlc.astype(np.uint8),
        data=data,
        is_error=(can_id & _CAN_ERR_FLAG) != 0,
        is_extended=extended,
        is_remote=remote,
        is_fd=is_fd,
        brs=(flags & _CANFD_BRS) != 0,
        esi=(flags & _CANFD_ESI) != 0,
    )


class RawCanReader:
    """Many frames per wakeup from a CAN_RAW socket into FrameBlocks.

    Parameters
    ----------
    sock : socket.socket
        A bound datagram socket delivering ``struct can_frame``/``canfd_frame`` records with
        ``SO_TIMESTAMPNS`` on (:meth:`open` makes one for a SocketCAN channel).
    width : int
        Data bytes per frame in the blocks (8, or 64 for CAN FD).
    batch : int
        Frames read at most per :meth:`recv_block` (the preallocated buffer's slots).

    Notes
    -----
    :meth:`recv_block` waits up to ``timeout`` for the first frame, then reads without
    blocking until the socket is empty or ``batch`` frames are in. ``drops`` is the socket's
    total drop count as the kernel last reported it with a frame (``SO_RXQ_OVFL``; 0 until a
    frame after a drop arrives). The attribute ``socket`` is the socket itself, so rigdaq's
    socket tuning (:func:`~rigdaq.bus.open.tune_socket`) applies to it as to a python-can bus.
    """

    def __init__(self, sock: socket.socket, *, width: int = 8, batch: int = 512) -> None:
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.socket = sock
        self.width = width
        self.batch = batch
        self.drops = 0
        sock.setblocking(False)
        self._buf = bytearray(batch * CANFD_MTU)
        view = memoryview(self._buf)
        self._slots = [[view[i * CANFD_MTU : (i + 1) * CANFD_MTU]] for i in range(batch)]
        self._frames = np.frombuffer(self._buf, np.uint8).reshape(batch, CANFD_MTU)
        self._stamps = bytearray(batch * _TIMESPEC.itemsize)
        self._stamp_view = memoryview(self._stamps)
        self._lengths = np.zeros(batch, np.int64)
        self._poll = select.poll()
        self._poll.register(sock, select.POLLIN)
        self._pending: OSError | None = None

    @classmethod
    def open(cls, channel: str, *, fd: bool = False, batch: int = 512) -> RawCanReader:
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
        return cls(sock, width=64 if fd else 8, batch=batch)

    def _read(self) -> int:
        """Read waiting frames into the buffer without blocking; how many."""
        recv = self.socket.recvmsg_into
        slots, stamps, lengths = self._slots, self._stamp_view, self._lengths
        ts = _TIMESPEC.itemsize
        n = 0
        try:
            while n < self.batch:
                size, anc, _, _ = recv(slots[n], _ANC_SIZE)
                lengths[n] = size
                for level, kind, value in anc:
                    if kind == _SO_TIMESTAMPNS and level == socket.SOL_SOCKET:
                        stamps[n * ts : n * ts + ts] = value
                    elif kind == _SO_RXQ_OVFL and level == socket.SOL_SOCKET:
                        self.drops = int.from_bytes(value[:4], sys.byteorder)
                n += 1
        except BlockingIOError:
            pass
        except OSError as exc:
            if not n:
                raise
            self._pending = exc
        return n

    def recv_block(self, timeout: float | None = None) -> FrameBlock | None:
        """The frames waiting (at most ``batch``), after waiting up to ``timeout`` [s] for one.

        Returns None when none arrived in time. A socket error is raised once the frames read
        before it have been returned.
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
        stamps = np.frombuffer(self._stamps, "=i8").reshape(self.batch, 2)
        return parse_frames(self._frames, self._lengths[:n], stamps[:n], self.width)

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
