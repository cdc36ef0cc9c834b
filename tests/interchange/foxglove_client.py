"""A minimal Foxglove WebSocket client (the ``websockets`` package): subscribe to every channel
the server advertises and collect the JSON messages that arrive."""

from __future__ import annotations

import asyncio
import json
import struct
import time
from collections.abc import Callable
from typing import Any

import websockets

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # binary opcode of a message on a subscription


async def _collect(
    url: str, seconds: float, on_subscribed: Callable[[], None] | None
) -> tuple[dict[str, list[dict[str, Any]]], dict[str, Any]]:
    got: dict[str, list[dict[str, Any]]] = {}
    channels: dict[str, Any] = {}
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL]) as ws:  # type: ignore[list-item]
        while not channels:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if msg["op"] == "advertise":
                channels = {c["topic"]: c for c in msg["channels"]}
        subs = {i: c["topic"] for i, c in enumerate(channels.values())}
        await ws.send(
            json.dumps(
                {
                    "op": "subscribe",
                    "subscriptions": [
                        {"id": i, "channelId": channels[t]["id"]} for i, t in subs.items()
                    ],
                }
            )
        )
        await asyncio.sleep(0.2)  # the server has taken the subscription in
        if on_subscribed is not None:
            on_subscribed()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                raw = await asyncio.wait_for(ws.recv(), max(0.01, end - time.monotonic()))
            except (TimeoutError, websockets.ConnectionClosed):
                break
            if isinstance(raw, bytes) and raw[0] == MESSAGE_DATA:
                _, sub, log_time = struct.unpack_from("<BIQ", raw)
                body = json.loads(raw[13:])
                got.setdefault(subs[sub], []).append({"log_time": log_time, **body})
    return got, channels


def collect(
    url: str, seconds: float, on_subscribed: Callable[[], None] | None = None
) -> tuple[dict[str, list[dict[str, Any]]], dict[str, Any]]:
    """Messages by topic received over ``seconds`` (after ``on_subscribed`` has run), and the
    advertised channels by topic."""
    return asyncio.run(_collect(url, seconds, on_subscribed))
