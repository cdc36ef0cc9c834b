"""Signal definitions: frozen dataclasses per kind, validated from a plain signal-library dict."""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Literal, TypeAlias

import numpy as np
from numpy.typing import NDArray

from rigdaq.errors import ConfigError, SignalError
from rigdaq.signals.bandlimited import SIGNS, Sign, band_limited_random
from rigdaq.signals.displacement import Block, sine_blocks
from rigdaq.signals.force import level_history
from rigdaq.signals.sweep import SWEEP_METHODS, SweepMethod, sine_sweep

__all__ = [
    "KINDS",
    "QUANTITIES",
    "SUPPORTED_VERSIONS",
    "UNITS",
    "BlocksSignal",
    "HistorySignal",
    "RandomSignal",
    "SignalDefinition",
    "SignalLibrary",
    "SweepSignal",
    "parse_library",
]

Quantity = Literal["displacement", "force"]
QUANTITIES: tuple[Quantity, ...] = ("displacement", "force")
UNITS: Mapping[str, str] = MappingProxyType({"displacement": "m", "force": "N"})
KINDS = ("blocks", "sine", "random", "sweep", "history")
SUPPORTED_VERSIONS = (1,)
Samples: TypeAlias = tuple[NDArray[np.float64], NDArray[np.float64]]


@dataclass(frozen=True)
class BlocksSignal:
    """Sinusoid blocks (kinds "blocks" and "sine"); see :func:`rigdaq.signals.sine_blocks`."""

    name: str
    kind: str
    quantity: Quantity
    description: str
    frequency: float
    taper: float
    transition: float
    phase: float
    blocks: tuple[Block, ...]

    def generate(self, sample_rate: float, seed: int | None = None) -> Samples:
        """Sample times and values at ``sample_rate`` (``seed`` is unused)."""
        return sine_blocks(
            self.blocks,
            self.frequency,
            sample_rate,
            taper=self.taper,
            transition=self.transition,
            phase=self.phase,
        )


@dataclass(frozen=True)
class RandomSignal:
    """Band-limited random displacement; see :func:`rigdaq.signals.band_limited_random`."""

    name: str
    kind: str
    quantity: Quantity
    description: str
    bandwidth: float
    rms: float
    sign: Sign
    duration: float
    taper: float
    seed: int
    offset_std: float

    def generate(self, sample_rate: float, seed: int | None = None) -> Samples:
        """Samples with the library's seed, or ``seed``; the noise stream is crc32 of the name."""
        return band_limited_random(
            self.duration,
            sample_rate,
            bandwidth=self.bandwidth,
            rms=self.rms,
            sign=self.sign,
            seed=self.seed if seed is None else seed,
            taper=self.taper,
            offset_std=self.offset_std,
            stream=zlib.crc32(self.name.encode()),
        )


@dataclass(frozen=True)
class SweepSignal:
    """Constant-amplitude sine sweep; see :func:`rigdaq.signals.sine_sweep`."""

    name: str
    kind: str
    quantity: Quantity
    description: str
    f0: float
    f1: float
    duration: float
    method: SweepMethod
    offset: float
    amplitude: float
    taper: float

    def generate(self, sample_rate: float, seed: int | None = None) -> Samples:
        """Sample times and values at ``sample_rate`` (``seed`` is unused)."""
        return sine_sweep(
            sample_rate,
            f0=self.f0,
            f1=self.f1,
            duration=self.duration,
            offset=self.offset,
            amplitude=self.amplitude,
            taper=self.taper,
            method=self.method,
        )


@dataclass(frozen=True)
class HistorySignal:
    """Levels with dwells joined by ramps; see :func:`rigdaq.signals.level_history`."""

    name: str
    kind: str
    quantity: Quantity
    description: str
    rate: float
    levels: tuple[tuple[float, float], ...]

    def generate(self, sample_rate: float, seed: int | None = None) -> Samples:
        """Sample times and values at ``sample_rate`` (``seed`` is unused)."""
        return level_history(self.levels, self.rate, sample_rate)


SignalDefinition: TypeAlias = BlocksSignal | RandomSignal | SweepSignal | HistorySignal


@dataclass(frozen=True)
class SignalLibrary:
    """A validated signal library: its version, default sample rate and signals by name."""

    version: int
    sample_rate: float
    signals: Mapping[str, SignalDefinition]

    def get(self, name: str) -> SignalDefinition:
        """The definition of ``name``; a SignalError lists the names there are."""
        if name not in self.signals:
            raise SignalError(f"no signal {name!r}; the library has {', '.join(self.signals)}")
        return self.signals[name]


class _Reader:
    """Reads typed values from one mapping of a library, naming the file and key on error."""

    def __init__(self, source: str, path: str, data: object, allowed: Sequence[str]) -> None:
        if not isinstance(data, Mapping):
            raise ConfigError(source, path, data, "a mapping")
        unknown = sorted(str(k) for k in data if k not in allowed)
        if unknown:
            where = f"{path}.{unknown[0]}" if path else unknown[0]
            raise ConfigError(
                source, where, data[unknown[0]], f"one of the keys {', '.join(allowed)}"
            )
        self.source, self.path, self.data = source, path, data

    def key(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def raw(self, key: str, default: object = None) -> Any:
        if key not in self.data:
            if default is None:
                raise ConfigError(self.source, self.key(key), None, "a value (missing)")
            return default
        return self.data[key]

    def number(
        self, key: str, low: float = -math.inf, default: float | None = None, strict: bool = False
    ) -> float:
        value = self.raw(key, default)
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not math.isfinite(value) or value < low or (strict and value == low):
            bound = "" if low == -math.inf else f" {'>' if strict else '>='} {low:g}"
            raise ConfigError(self.source, self.key(key), value, f"a number{bound}")
        return float(value)

    def choice(self, key: str, choices: Sequence[str], default: str | None = None) -> Any:
        value = self.raw(key, default)
        if value not in choices:
            raise ConfigError(self.source, self.key(key), value, f"one of {', '.join(choices)}")
        return value

    def text(self, key: str) -> str:
        value = self.raw(key, "")
        if not isinstance(value, str):
            raise ConfigError(self.source, self.key(key), value, "a string")
        return value

    def integer(self, key: str) -> int:
        value = self.raw(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise ConfigError(self.source, self.key(key), value, "an integer >= 0")
        return value


_COMMON = ("kind", "quantity", "description")
_KEYS: Mapping[str, tuple[str, ...]] = {
    "blocks": (*_COMMON, "frequency", "taper", "transition", "phase", "blocks"),
    "sine": (*_COMMON, "frequency", "taper", "phase", "offset", "amplitude", "cycles"),
    "random": (*_COMMON, "bandwidth", "rms", "sign", "duration", "taper", "seed", "offset_std"),
    "sweep": (*_COMMON, "f0", "f1", "duration", "method", "offset", "amplitude", "taper"),
    "history": (*_COMMON, "rate", "levels"),
}


def parse_library(data: object, source: str = "<signal library>") -> SignalLibrary:
    """Validate a signal-library dict (the content of ``rigs/signals.yaml``).

    Parameters
    ----------
    data : mapping
        ``{"version": 1, "sample_rate": Hz, "signals": {name: definition}}``; the definition
        keys per kind are documented in ``docs/signals.md``.
    source : str
        Where the dict came from, for error messages.

    Raises
    ------
    ConfigError
        Naming the source, the key path, the value and what was expected.
    """
    top = _Reader(source, "", data, ("version", "sample_rate", "signals"))
    version = top.raw("version")
    if (
        not isinstance(version, int)
        or isinstance(version, bool)
        or version not in SUPPORTED_VERSIONS
    ):
        raise ConfigError(
            source,
            "version",
            version,
            f"a supported version ({', '.join(map(str, SUPPORTED_VERSIONS))})",
        )
    rate = top.number("sample_rate", low=0.0, strict=True)
    signals = top.raw("signals")
    if not isinstance(signals, Mapping) or not signals:
        raise ConfigError(source, "signals", signals, "a non-empty mapping of name: definition")
    parsed = {
        _name(source, name): _definition(source, str(name), d, rate) for name, d in signals.items()
    }
    return SignalLibrary(int(version), rate, MappingProxyType(parsed))


def _name(source: str, name: object) -> str:
    if not isinstance(name, str) or not name:
        raise ConfigError(source, f"signals.{name}", name, 'a string name (quote numbers: "1")')
    return name


def _definition(source: str, name: str, data: object, rate: float) -> SignalDefinition:
    path = f"signals.{name}"
    kind = data.get("kind") if isinstance(data, Mapping) else None
    if not isinstance(kind, str) or kind not in _KEYS:
        raise ConfigError(source, f"{path}.kind", kind, f"one of {', '.join(KINDS)}")
    r = _Reader(source, path, data, _KEYS[kind])
    head = {
        "name": name,
        "kind": kind,
        "quantity": r.choice("quantity", QUANTITIES),
        "description": r.text("description"),
    }
    try:
        definition = _BUILDERS[kind](r, head)
        definition.generate(rate)
    except SignalError as exc:
        raise ConfigError(source, path, name, f"a definition that generates ({exc})") from exc
    return definition


def _blocks(r: _Reader, head: dict[str, Any]) -> SignalDefinition:
    blocks = r.raw("blocks")
    if not isinstance(blocks, list) or not blocks:
        raise ConfigError(r.source, r.key("blocks"), blocks, "a non-empty list of blocks")
    keys = ("offset", "amplitude", "cycles")
    parsed = tuple(
        _block(_Reader(r.source, f"{r.path}.blocks[{i}]", b, keys)) for i, b in enumerate(blocks)
    )
    return BlocksSignal(
        **head,
        frequency=r.number("frequency", 0.0, strict=True),
        taper=r.number("taper", 0.0),
        transition=r.number("transition", 0.0),
        phase=math.radians(r.number("phase", default=0.0)),
        blocks=parsed,
    )


def _sine(r: _Reader, head: dict[str, Any]) -> SignalDefinition:
    return BlocksSignal(
        **head,
        frequency=r.number("frequency", 0.0, strict=True),
        taper=r.number("taper", 0.0),
        transition=0.0,
        phase=math.radians(r.number("phase", default=0.0)),
        blocks=(_block(r),),
    )


def _block(r: _Reader) -> Block:
    return Block(
        r.number("offset"), r.number("amplitude", 0.0), r.number("cycles", 0.0, strict=True)
    )


def _random(r: _Reader, head: dict[str, Any]) -> SignalDefinition:
    if head["quantity"] != "displacement":
        raise ConfigError(r.source, r.key("quantity"), head["quantity"], "displacement")
    sign = r.choice("sign", SIGNS)
    if sign != "both" and "offset_std" in r.data:
        raise ConfigError(
            r.source,
            r.key("offset_std"),
            r.data["offset_std"],
            "no offset_std unless sign is both (the sign sets the offset)",
        )
    return RandomSignal(
        **head,
        bandwidth=r.number("bandwidth", 0.0, strict=True),
        rms=r.number("rms", 0.0, strict=True),
        sign=sign,
        duration=r.number("duration", 0.0, strict=True),
        taper=r.number("taper", 0.0, strict=True),
        seed=r.integer("seed"),
        offset_std=r.number("offset_std", default=0.0),
    )


def _sweep(r: _Reader, head: dict[str, Any]) -> SignalDefinition:
    return SweepSignal(
        **head,
        f0=r.number("f0", 0.0, strict=True),
        f1=r.number("f1", 0.0, strict=True),
        duration=r.number("duration", 0.0, strict=True),
        method=r.choice("method", SWEEP_METHODS, default="logarithmic"),
        offset=r.number("offset"),
        amplitude=r.number("amplitude", 0.0),
        taper=r.number("taper", 0.0, strict=True),
    )


def _history(r: _Reader, head: dict[str, Any]) -> SignalDefinition:
    levels = r.raw("levels")
    if not (isinstance(levels, list) and levels and all(_is_pair(p) for p in levels)):
        raise ConfigError(r.source, r.key("levels"), levels, "a list of [level, dwell] pairs")
    pairs = tuple((float(v), float(d)) for v, d in levels)
    return HistorySignal(**head, rate=r.number("rate", 0.0, strict=True), levels=pairs)


def _is_pair(item: object) -> bool:
    return isinstance(item, list) and len(item) == 2 and all(_is_number(v) for v in item)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


_BUILDERS: Mapping[str, Callable[[_Reader, dict[str, Any]], SignalDefinition]] = {
    "blocks": _blocks,
    "sine": _sine,
    "random": _random,
    "sweep": _sweep,
    "history": _history,
}
