"""Frozen dataclasses for the CAN section of a rig file: buses, channel map, setpoint stream."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rigdaq.config._reader import read_text
from rigdaq.errors import ConfigError


def load_dbc(dbc: Path, file: object, key: str) -> Any:
    """A DBC file parsed by cantools; any file cantools cannot read is a ConfigError.

    The file is read through :func:`~rigdaq.config._reader.read_text` first (a regular UTF-8
    file, size-limited: the text a run embeds in its recording), then parsed from that text,
    so a FIFO or a device never reaches cantools.
    """
    import cantools  # deferred: only rig loading needs it

    text = read_text(dbc)
    try:
        return cantools.database.load_string(text, database_format="dbc")
    except (cantools.database.UnsupportedDatabaseFormatError, ValueError, KeyError) as exc:
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        expected = f"a DBC file cantools reads ({first[:120]})"
        raise ConfigError(file, key, str(dbc), expected) from None


@dataclass(frozen=True)
class BusConfig:
    """One CAN bus as python-can opens it.

    ``interface`` and ``channel`` go to ``can.Bus`` unchanged (any interface python-can supports);
    ``bitrate`` is used for bus-load estimates and passed where the interface takes it;
    ``dbc`` is the absolute path of the DBC file describing the frames on this bus.
    """

    name: str
    interface: str
    channel: str
    bitrate: int
    fd: bool
    dbc: Path


@dataclass(frozen=True)
class ChannelSource:
    """Where one named channel (a cell such as ``L4``, or ``displacement``) comes from."""

    name: str
    bus: str
    message: str
    signal: str


@dataclass(frozen=True)
class SetpointConfig:
    """The actuator setpoint stream: bus, DBC message and rate [Hz]."""

    bus: str
    message: str
    rate: float


@dataclass(frozen=True)
class CanConfig:
    """The whole CAN section of a rig file.

    ``sample_rate`` [Hz] is the amplifiers' common sample clock; every device frame carries the
    sample counter of that clock, so channels are aligned by counter, never by arrival time.
    """

    buses: tuple[BusConfig, ...]
    channels: tuple[ChannelSource, ...]
    setpoint: SetpointConfig
    sample_rate: float

    def bus(self, name: str) -> BusConfig:
        """The bus called ``name`` (KeyError if absent; the loader guarantees references exist)."""
        for b in self.buses:
            if b.name == name:
                return b
        raise KeyError(name)

    def channel(self, name: str) -> ChannelSource:
        """The source of channel ``name``."""
        for c in self.channels:
            if c.name == name:
                return c
        raise KeyError(name)
