"""Strict YAML reading: safe loading, key paths, unknown-key refusal, SI quantities with units."""

from __future__ import annotations

import contextlib
import datetime as dt
import hashlib
import math
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

from rigdaq.errors import ConfigError, shown
from rigdaq.fileio import MAX_FILE_BYTES, read_bytes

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

MAX_NESTING = 32
"""Deepest YAML nesting accepted (the shipped files nest 5 levels)."""

NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
"""Names of cells, buses and channels: they become file names and HDF5 groups, so no path
separators, no dots, no leading digit or dash, at most 64 characters."""


def check_name(file: object, key: str, value: object, what: str = "name") -> str:
    """``value`` if it is a :data:`NAME`, else a ConfigError naming ``key``."""
    if not isinstance(value, str) or not NAME.fullmatch(value):
        raise ConfigError(
            file, key, value, f"a {what}: a letter, then letters, digits, '_' or '-' (<= 64)"
        )
    return value


def read_text(path: Path, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes (ConfigError otherwise)."""
    data = read_bytes(path, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(path, "", f"byte {exc.start} not UTF-8", "a UTF-8 text file") from None


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate keys and nesting deeper than MAX_NESTING."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_NESTING:
                raise yaml.YAMLError(f"nesting deeper than {MAX_NESTING} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                hash(key)
            except TypeError:
                raise yaml.YAMLError(f"a key that is not a scalar at line {line}") from None
            if key in seen:
                raise yaml.YAMLError(
                    f"duplicate key {shown(key, 40)} at line {line} (first at line {seen[key]})"
                )
            seen[key] = line
        return super().construct_mapping(node, deep)


def parse_yaml(path: Path, text: str) -> Any:
    """YAML text read strictly (safe types only, no duplicate keys, bounded nesting)."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # a SafeLoader subclass
    except yaml.YAMLError as exc:
        text = " ".join(str(exc).split())  # PyYAML's multi-line message on one line
        raise ConfigError(path, "", text[:160], "valid YAML") from None
    except (ValueError, OverflowError, RecursionError) as exc:  # impossible dates, e.g. Feb 30
        raise ConfigError(path, "", str(exc).splitlines()[0], "valid YAML values") from None


def load_yaml(path: Path) -> Any:
    """Read a YAML file strictly; a missing, irregular, oversized or malformed file is a
    ConfigError naming it."""
    return parse_yaml(path, read_text(path))


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def file_hash(path: Path) -> str:
    """sha256 of a file's bytes, as ``sha256:<hex>`` (recorded with every run)."""
    return "sha256:" + hashlib.sha256(read_bytes(path)).hexdigest()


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

    def name(self, name: str) -> str:
        """The value of key ``name``, which must be a :data:`NAME`."""
        return check_name(self.file, self.key(name), self.raw(name))

    def existing_file(self, name: str, base: Path, what: str) -> Path | None:
        """The existing file named by key ``name`` (relative to ``base``); None if absent."""
        if not self.has(name):
            return None
        try:
            path = (base / self.text(name)).resolve()
            found = path.is_file()
        except (OSError, ValueError):  # a name too long, a NUL byte, a symlink loop
            raise self.error(name, f"a path to an existing {what}") from None
        if not found:
            raise self.error(name, f"an existing {what} (looked for {shown(str(path))})")
        if path.stat().st_size > MAX_FILE_BYTES:
            raise self.error(name, f"a {what} of at most {MAX_FILE_BYTES} bytes")
        return path

    def flag(self, name: str, default: bool | None = None) -> bool:
        if default is not None and name not in self.data:
            return default
        v = self.raw(name)
        if not isinstance(v, bool):
            raise self.error(name, "true or false")
        return v

    def parsed_file(
        self, name: str, base: Path, what: str, parse: Callable[[Path], object]
    ) -> Path | None:
        """The existing file named by key ``name`` that ``parse`` accepts; None if absent.

        ``what`` says what such a file is and holds; a ConfigError of ``parse`` becomes one
        naming this file and key, ``what``, and where the named file failed.
        """
        path = self.existing_file(name, base, what)
        if path is not None:
            try:
                parse(path)
            except ConfigError as exc:
                where = f"{exc.key}: " if exc.key else ""
                raise self.error(
                    name, f"{what}; {shown(str(path), 60)} is not one ({where}{exc.expected})"
                ) from None
        return path

    def date(self, name: str, latest: dt.date | None = None) -> str:
        """An ISO date ``YYYY-MM-DD`` (a YAML date or a string), not after ``latest`` if given."""
        v = self.raw(name)
        day: dt.date | None = v if isinstance(v, dt.date) else None
        if isinstance(v, str):
            with contextlib.suppress(ValueError):
                day = dt.date.fromisoformat(v)
        if day is None:
            raise self.error(name, "a date YYYY-MM-DD")
        if latest is not None and (day.date() if isinstance(day, dt.datetime) else day) > latest:
            raise ConfigError(
                self.file, self.key(name), day.isoformat(), f"a date not later than {latest}"
            )
        return day.isoformat()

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
        between: tuple[float, float] | None = None,
    ) -> float:
        """A number in SI units, or a string '<number> <unit>' with a unit of ``dimension``;
        within ``between`` (SI, inclusive) where given."""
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
        if isinstance(value, int) and abs(value) > 10**30:
            raise ConfigError(self.file, k, value, f"a finite {dimension}")
        if isinstance(value, int | float):
            number = float(value)
        elif isinstance(value, str) and len(value) > 64:
            raise ConfigError(self.file, k, value, expected)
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
        if between is not None and not between[0] <= number <= between[1]:
            lo, hi = between
            raise ConfigError(self.file, k, value, f"a {dimension} in [{lo:g}, {hi:g}] {si}")
        return number

    def quantities(
        self, name: str, dimension: str, count: int, between: tuple[float, float]
    ) -> tuple[float, ...]:
        """A flat list of ``count`` quantities of ``dimension``, each within ``between`` (SI)."""
        v = self.raw(name)
        lo, hi = between
        what = f"a list of {count} {dimension}s, each in [{lo:g}, {hi:g}] {SI_UNIT[dimension]}"
        if not isinstance(v, list) or len(v) != count or any(isinstance(x, list | dict) for x in v):
            raise self.error(name, what)
        return tuple(
            self.quantity(name, dimension, value=x, key=f"{self.key(name)}[{i}]", between=between)
            for i, x in enumerate(v)
        )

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
