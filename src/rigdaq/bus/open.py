"""Opening every bus of a rig's CAN section through python-can, and SocketCAN socket tuning.

rigdaq adds no bus abstraction of its own: a bus is whatever ``can.Bus`` returns for the rig
file's interface and channel. Buses are opened with ``ignore_config=True`` so that a stray
``~/can.conf`` or ``CAN_*`` environment variable on a rig PC cannot change a test.

On SocketCAN (detected by the socket's address family, not by the interface name) the receive
buffer is raised above the ~320-frame default and the socket's drop count is read with
``SO_MEMINFO`` (python-can enables neither). ``SO_RXQ_OVFL`` is not set on python-can's
sockets: its ``capture_message`` sizes its ancillary buffer for the timestamp alone, so the
kernel's drop count message would be truncated away (MSG_CTRUNC) without any error. The
acquisition's own raw socket (:mod:`rigdaq.bus.rawcan`) has it on.

On ``udp_multicast`` (python-can's bus between processes of one host) each socket is kept to its
own group (Linux otherwise delivers every group joined on the host to a socket bound to the
port, so parallel links would hear each other) and its receive buffer is raised the same way
(the ~280-datagram default holds 70 ms of a 500 Hz rig's frames).
"""

from __future__ import annotations

import contextlib
import os
import socket
import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, Any

import can

from rigdaq.config.can import BusConfig, CanConfig
from rigdaq.errors import BusError

if TYPE_CHECKING:
    from rigdaq.bus.rawcan import RawCanReader

__all__ = [
    "BusSet",
    "SocketInfo",
    "discard_received",
    "kernel_drops",
    "open_bus",
    "open_buses",
    "receive_nothing",
    "tune_socket",
]

_AF_CAN = 29
_SO_RCVBUFFORCE = 33
_SO_MEMINFO = 55
_SK_MEMINFO_DROPS = 8
_IP_MULTICAST_ALL = 49  # linux/in.h
_SOL_CAN_RAW = 101  # SOL_CAN_BASE + CAN_RAW (linux/can/raw.h)
_CAN_RAW_FILTER = 1
_IP_MULTICAST_ALL = 49  # linux/in.h; not in Python's socket module
#: Receive buffer asked for on SocketCAN [bytes]; the kernel doubles it and caps SO_RCVBUF at
#: net.core.rmem_max unless the process may use SO_RCVBUFFORCE (CAP_NET_ADMIN).
DEFAULT_RCVBUF = 8 * 1024 * 1024


def open_bus(cfg: BusConfig, **kwargs: Any) -> can.BusABC:
    """Open one bus as the rig file describes it (any python-can interface).

    Extra keyword arguments go to ``can.Bus`` (e.g. ``receive_own_messages``).

    Raises
    ------
    BusError
        python-can cannot open it (unknown interface, missing driver, no such channel).
    """
    args: dict[str, Any] = {"bitrate": cfg.bitrate, "fd": cfg.fd, **kwargs}
    try:
        bus = can.Bus(channel=cfg.channel, interface=cfg.interface, ignore_config=True, **args)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        raise BusError(
            f"cannot open bus {cfg.name!r} ({cfg.interface}:{cfg.channel}): {exc}"
        ) from exc
    if cfg.interface == "udp_multicast":
        own_group_only(bus)
    return bus


def own_group_only(bus: can.BusABC, rcvbuf: int = DEFAULT_RCVBUF) -> None:
    """A ``udp_multicast`` bus receives only its own group, with a large receive buffer.

    python-can binds every such bus to the same port on any address, and Linux then delivers
    to it the datagrams of every group any socket of the machine has joined on that port
    (``IP_MULTICAST_ALL``, on by default): two rigs on two groups would hear each other's
    frames. Clearing the option (Linux only; elsewhere nothing changes) keeps them apart; what
    other groups queued before it was cleared is drained. The receive buffer is raised as on
    SocketCAN (the ~280-datagram default holds 70 ms of a 500 Hz rig's frames).
    """
    option = getattr(socket, "IP_MULTICAST_ALL", _IP_MULTICAST_ALL)  # linux/in.h: 49
    try:
        sock = socket.socket(fileno=os.dup(bus.fileno()))
    except (OSError, NotImplementedError, ValueError):
        return
    with sock:
        if sock.family != socket.AF_INET:
            return
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.IPPROTO_IP, option, 0)
        for opt in (_SO_RCVBUFFORCE, socket.SO_RCVBUF):
            try:
                sock.setsockopt(socket.SOL_SOCKET, opt, rcvbuf)
                break
            except OSError:
                continue
        while True:  # what other groups put in the queue before the option was cleared
            try:
                sock.recv(65536, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                return


def _can_socket(bus: can.BusABC | RawCanReader) -> socket.socket | None:
    sock = getattr(bus, "socket", None)
    if isinstance(sock, socket.socket) and sock.family == _AF_CAN:
        return sock
    return None


@dataclass(frozen=True)
class SocketInfo:
    """What socket tuning achieved: effective receive buffer [bytes] (None: not SocketCAN)."""

    rcvbuf_bytes: int | None
    note: str


def tune_socket(bus: can.BusABC | RawCanReader, rcvbuf: int = DEFAULT_RCVBUF) -> SocketInfo:
    """Raise a SocketCAN bus's (or raw reader's) receive buffer; a no-op with a note on other
    interfaces."""
    sock = _can_socket(bus)
    if sock is None:
        return SocketInfo(None, "not a SocketCAN socket: buffer set by the interface")
    for opt in (_SO_RCVBUFFORCE, socket.SO_RCVBUF):
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, rcvbuf)
            break
        except OSError:
            continue
    got = sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    note = "" if got >= rcvbuf else f"capped at {got} B (raise net.core.rmem_max)"
    return SocketInfo(got, note)


def receive_nothing(bus: can.BusABC) -> bool:
    """Make a send-only bus queue no received frames, where the interface can.

    Every bus on a channel gets a copy of every frame; one that only sends never reads them, so
    they pile up (python-can's virtual bus: an unbounded queue of Message objects, a memory leak
    whose garbage-collection pauses grow until they stall the setpoint thread; SocketCAN: a full
    receive buffer). On SocketCAN an empty ``CAN_RAW_FILTER`` makes the kernel deliver nothing:
    returns True. Elsewhere returns False, and the bus's owner must discard what arrives.
    """
    sock = _can_socket(bus)
    if sock is None:
        return False
    try:
        sock.setsockopt(_SOL_CAN_RAW, _CAN_RAW_FILTER, b"")
    except OSError:
        return False
    return True


def discard_received(bus: can.BusABC, limit: int = 10_000) -> int:
    """Throw away up to ``limit`` frames waiting on a send-only bus; returns how many.

    For the interfaces where :func:`receive_nothing` cannot stop delivery (python-can's
    ``virtual``); a receive error ends the draining quietly (the next send reports the bus).
    """
    n = 0
    while n < limit:
        try:
            if bus.recv(0.0) is None:
                break
        except (can.CanError, OSError):
            break
        n += 1
    return n


def kernel_drops(bus: can.BusABC | RawCanReader) -> int | None:
    """Frames the kernel dropped on this bus's socket since it opened (None: not available).

    Notes
    -----
    Reads ``SO_MEMINFO`` (Linux >= 4.6), whose ninth word is the socket's ``sk_drops``: frames
    refused because the receive queue was full.
    """
    sock = _can_socket(bus)
    if sock is None:
        return None
    try:
        raw = sock.getsockopt(socket.SOL_SOCKET, _SO_MEMINFO, 4 * (_SK_MEMINFO_DROPS + 1))
    except OSError:
        return None
    if len(raw) < 4 * (_SK_MEMINFO_DROPS + 1):
        return None
    return int(struct.unpack_from("I", raw, 4 * _SK_MEMINFO_DROPS)[0])


class BusSet(Mapping[str, can.BusABC]):
    """Every bus of a CAN section, opened; a mapping name -> bus and a context manager.

    ``close()`` shuts every bus down and is safe to call twice.
    """

    def __init__(self, config: CanConfig, **kwargs: Any) -> None:
        self.config = config
        self._buses: dict[str, can.BusABC] = {}
        try:
            for b in config.buses:
                self._buses[b.name] = open_bus(b, **kwargs)
        except BusError:
            self.close()
            raise

    def __getitem__(self, name: str) -> can.BusABC:
        return self._buses[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._buses)

    def __len__(self) -> int:
        return len(self._buses)

    def close(self) -> None:
        """Shut every bus down (idempotent)."""
        buses, self._buses = self._buses, {}
        for bus in buses.values():
            bus.shutdown()

    def __enter__(self) -> BusSet:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def open_buses(config: CanConfig, **kwargs: Any) -> BusSet:
    """Open every bus of ``config`` (see :class:`BusSet`)."""
    return BusSet(config, **kwargs)
