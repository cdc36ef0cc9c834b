"""Bounded buffers from a bus's receive thread to the consumer, that never block the receiver.

:class:`FrameRing` holds python-can messages, :class:`BlockRing` the
:class:`~rigdaq.canmodel.frames.Frames` blocks of the batch SocketCAN reader; each refuses what
does not fit and counts it (``lost``: the link health's ``buffer_full``), never hidden, and
keeps its high-water mark. One producer thread and one consumer thread each.
"""

from __future__ import annotations

import collections

import can

from rigdaq.canmodel.frames import Frames

__all__ = ["BlockRing", "FrameRing"]


class FrameRing:
    """Bounded single-producer, single-consumer buffer of frames.

    ``put`` never blocks: with ``capacity`` frames waiting, the new frame is refused (False) and
    counted in ``lost``. ``high_water`` is the most frames ever waiting.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.lost = 0
        self.high_water = 0
        self._q: collections.deque[can.Message] = collections.deque()

    def __len__(self) -> int:
        return len(self._q)

    def put(self, msg: can.Message) -> bool:
        """Append a frame; False (and counted) if the ring is full."""
        n = len(self._q)
        if n >= self.capacity:
            self.lost += 1
            return False
        self._q.append(msg)
        if n + 1 > self.high_water:
            self.high_water = n + 1
        return True

    def drain(self, max_frames: int | None = None) -> list[can.Message]:
        """Take up to ``max_frames`` frames (all waiting by default), oldest first."""
        n = len(self._q) if max_frames is None else min(max_frames, len(self._q))
        pop = self._q.popleft
        return [pop() for _ in range(n)]

    def block(self, max_frames: int | None, width: int) -> Frames:
        """:meth:`drain` packed into a Frames block of ``width`` data bytes."""
        return Frames.from_messages(self.drain(max_frames), width)


class BlockRing:
    """Bounded single-producer, single-consumer buffer of frames that arrive in blocks.

    The counterpart of :class:`FrameRing` for the batch SocketCAN reader: ``put`` takes a
    whole :class:`~rigdaq.canmodel.frames.Frames` block, accepts the frames that fit in ``capacity``
    and returns how many; the rest are counted in ``lost``. ``len`` is the frames waiting.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.lost = 0
        self.high_water = 0
        self._q: collections.deque[Frames] = collections.deque()
        self._put = 0  # written by the producer only
        self._taken = 0  # written by the consumer only

    def __len__(self) -> int:
        return self._put - self._taken

    def put(self, block: Frames) -> int:
        """Append the frames of ``block`` that fit; returns how many (the first ones)."""
        waiting = len(self)
        k = min(len(block), self.capacity - waiting)
        self.lost += len(block) - k
        if k > 0:
            self._q.append(block if k == len(block) else block.take(slice(0, k)))
            self._put += k
            self.high_water = max(self.high_water, waiting + k)
        return max(k, 0)

    def block(self, max_frames: int | None, width: int) -> Frames:
        """Take up to ``max_frames`` frames (all waiting by default), oldest first."""
        want = len(self) if max_frames is None else min(max_frames, len(self))
        parts: list[Frames] = []
        got = 0
        while got < want:
            b = self._q.popleft()
            if got + len(b) > want:
                cut = want - got
                self._q.appendleft(b.take(slice(cut, None)))
                b = b.take(slice(0, cut))
            parts.append(b)
            got += len(b)
        self._taken += got
        return Frames.concatenate(parts) if parts else Frames.empty(width)
