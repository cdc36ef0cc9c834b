"""Strict YAML reading: safe loading, key paths, unknown-key refusal, SI quantities with units."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from rigdaq.errors import ConfigError

# unit -> (dimension, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "m": ("length", 1.0),
    "mm": ("length", 1e-3),
    "cm": ("length", 1e-2),
    "um": ("length", 1e-6),
    "m^2": ("area", 1.0),
    "mm^2": ("area", 1e-6),
    "cm^2": ("area", 1e-4),
    "N": ("force", 1.0),
    "kN": ("force", 1e3),
    "kgf": ("force", 9.80665),
    "Pa": ("pressure", 1.0),
    "MPa": ("pressure", 1e6),
    "GPa": ("pressure", 1e9),
    "Hz": ("frequency", 1.0),
    "kHz": ("frequency", 1e3),
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "m/s": ("velocity", 1.0),
    "mm/s": ("velocity", 1e-3),
    "m/s^2": ("acceleration", 1.0),
    "N.m": ("moment", 1.0),
    "bit/s": ("bitrate", 1.0),
    "1": ("dimensionless", 1.0),
    "kbit/s": ("bitrate", 1e3),
    "Mbit/s": ("bitrate", 1e6),
}
SI_UNIT = {dim: u for u, (dim, f) in UNITS.items() if f == 1.0}


def load_yaml(path: Path) -> Any:
    """Read a YAML file with ``yaml.safe_load``; a missing or malformed file is a ConfigError."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(path, "", "missing file", "an existing file") from None
    except OSError as exc:
        raise ConfigError(path, "", exc.strerror, "a readable file") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(path, "", str(exc).splitlines()[0], "valid YAML") from None


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def file_hash(path: Path) -> str:
    """sha256 of a file's bytes, as ``sha256:<hex>`` (recorded with every run)."""
    return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()


class Node:
    """A mapping from a YAML file with its key path, for precise error messages."""

    def __init__(self, file: Path, data: Any, path: str = "") -> None:
        self.file, self.path = file, path
        if not isinstance(data, Mapping):
            raise ConfigError(file, path or "(top level)", data, "a mapping of keys to values")
        self.data: Mapping[str, Any] = data

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, expected: str) -> ConfigError:
        return ConfigError(self.file, self.key(name), self.data.get(name), expected)

    def only(self, *allowed: str) -> None:
        """Refuse keys other than ``allowed``."""
        for k in self.data:
            if k not in allowed:
                raise ConfigError(
                    self.file,
                    self.key(str(k)),
                    self.data[k],
                    f"one of the keys {', '.join(allowed)}",
                )

    def has(self, name: str) -> bool:
        return name in self.data and self.data[name] is not None

    def raw(self, name: str) -> Any:
        if name not in self.data:
            raise ConfigError(self.file, self.key(name), "missing key", "a value")
        return self.data[name]

    def node(self, name: str) -> Node:
        return Node(self.file, self.raw(name), self.key(name))

    def text(self, name: str, default: str | None = None, choices: tuple[str, ...] = ()) -> str:
        if default is not None and name not in self.data:
            return default
        v = self.raw(name)
        if not isinstance(v, str) or not v:
            raise self.error(name, "a non-empty string")
        if choices and v not in choices:
            raise self.error(name, f"one of {', '.join(choices)}")
        return v

    def existing_file(self, name: str, base: Path, what: str) -> Path | None:
        """The existing file named by key ``name`` (relative to ``base``); None if absent."""
        if not self.has(name):
            return None
        path = (base / self.text(name)).resolve()
        if not path.is_file():
            raise self.error(name, f"an existing {what} (looked for {path})")
        return path

    def flag(self, name: str, default: bool | None = None) -> bool:
        if default is not None and name not in self.data:
            return default
        v = self.raw(name)
        if not isinstance(v, bool):
            raise self.error(name, "true or false")
        return v

    def integer(self, name: str, default: int | None = None) -> int:
        if default is not None and name not in self.data:
            return default
        v = self.raw(name)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(name, "an integer")
        return v

    def quantity(
        self,
        name: str,
        dimension: str,
        default: float | None = None,
        positive: bool = False,
        value: Any = None,
        key: str | None = None,
    ) -> float:
        """A number in SI units, or a string '<number> <unit>' with a unit of ``dimension``."""
        if value is None:
            if default is not None and name not in self.data:
                return default
            value = self.raw(name)
        k = key or self.key(name)
        si = SI_UNIT[dimension]
        units = ", ".join(u for u, (d, _) in UNITS.items() if d == dimension)
        expected = f"a {dimension} in {si}, as a number or '<number> <unit>' with unit {units}"
        number: float
        if isinstance(value, bool):
            raise ConfigError(self.file, k, value, expected)
        if isinstance(value, int | float):
            number = float(value)
        elif isinstance(value, str) and _is_float(value):
            number = float(value)  # YAML 1.1 reads 207e9 (no dot, no sign) as a string
        elif isinstance(value, str):
            parts = value.split()
            if len(parts) != 2 or parts[1] not in UNITS or UNITS[parts[1]][0] != dimension:
                raise ConfigError(self.file, k, value, expected)
            try:
                number = float(parts[0]) * UNITS[parts[1]][1]
            except ValueError:
                raise ConfigError(self.file, k, value, expected) from None
        else:
            raise ConfigError(self.file, k, value, expected)
        if not math.isfinite(number):
            raise ConfigError(self.file, k, value, f"a finite {dimension}")
        if positive and number <= 0:
            raise ConfigError(self.file, k, value, f"a {dimension} > 0")
        return number

    def pair(self, name: str, dimension: str) -> tuple[float, float]:
        """A [low, high] list of two quantities with low < high."""
        v = self.raw(name)
        if not isinstance(v, list) or len(v) != 2:
            raise self.error(name, f"a list [low, high] of two {dimension} values")
        lo = self.quantity(name, dimension, value=v[0], key=f"{self.key(name)}[0]")
        hi = self.quantity(name, dimension, value=v[1], key=f"{self.key(name)}[1]")
        if not lo < hi:
            raise self.error(name, f"[low, high] with low < high ({dimension})")
        return lo, hi
