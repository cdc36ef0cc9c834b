"""CiA 404 input scaling held by the node: CiA 303-2 unit codes and decimal digits (pure).

A CiA 404 measuring device keeps each input's unit and scaling in its object dictionary, where
the lab can change them (the vendor's tool): **AI Physical Unit PV** (0x6131, sub i per input,
UNSIGNED32) and **AI Decimal Digits PV** (0x6132, sub i, UNSIGNED8: physical value = raw /
10^digits; 1234 with 2 digits is 12.34). The unit is a CiA 303-2 code:

====================  =========================================================================
bits 31-24            SI prefix, a signed power of ten (0xFD = 10^-3, 0xFA = 10^-6, 0x03 = 10^3)
bits 23-16            unit index of the numerator (0x00 dimensionless, 0x01 m, 0x21 N, 0x26 V)
bits 15-8             unit index of the denominator (0x00 none; 0x03 s gives m/s)
bits 7-0              reserved, 0
====================  =========================================================================

A bridge ratio or a strain is a ratio of like units: its code is the dimensionless index with
the prefix (mV/V and mm/m are both 0xFD000000); a node may also write the ratio out (V over V,
0xFD262600), which is accepted as the same unit. So the code checks a ratio's or strain's
scale, never which of the two it is; the EDS's ``Unit`` says that.

Pairing (kept small): a mapped integer process value **0x7130 or 0x9130 sub i** (AI Input PV,
INTEGER16/INTEGER32) has its unit in 0x6131 sub i and its digits in 0x6132 sub i.
:func:`mismatch` compares what the node holds with the EDS entry's ``Unit`` and ``Factor``
(:class:`rigdaq.canmodel.pdo.PdoEntry`), which the bus's decoder was built from.
"""

from __future__ import annotations

import math

from rigdaq.canmodel.pdo import PdoEntry

__all__ = [
    "DECIMAL_DIGITS",
    "NOT_IN_EDS",
    "NOT_REPORTED",
    "PHYSICAL_UNIT",
    "PROCESS_VALUES",
    "UNITS",
    "check",
    "digits_of",
    "mismatch",
    "scaling_objects",
    "unit_code",
    "unit_matches",
    "unit_text",
]

#: AI Physical Unit PV (CiA 404): UNSIGNED32, a CiA 303-2 unit code per input.
PHYSICAL_UNIT = 0x6131
#: AI Decimal Digits PV (CiA 404): UNSIGNED8 per input, physical value = raw / 10^digits.
DECIMAL_DIGITS = 0x6132
#: Integer AI Input PV objects (INTEGER16, INTEGER32) whose sub i 0x6131/0x6132 sub i scale.
PROCESS_VALUES = (0x7130, 0x9130)

#: An object the EDS does not declare, and one the node answers "object does not exist" for.
NOT_IN_EDS = "not in the EDS"
NOT_REPORTED = "not reported by the node"

#: CiA 303-2 unit indices rigdaq knows, and their symbols.
_SYMBOLS = {0x00: "", 0x01: "m", 0x21: "N", 0x26: "V"}
#: SI prefixes by power of ten (CiA 303-2 prefix byte as a signed integer).
_PREFIXES = {-9: "n", -6: "u", -3: "m", -2: "c", -1: "d", 0: "", 3: "k", 6: "M", 9: "G"}
_V, _M, _N = 0x26, 0x01, 0x21

#: Cell units (:data:`rigdaq.loadcell.units.CELL_UNITS`) as (power of ten, numerator index,
#: denominator index): a ratio or strain as a ratio of like units, a force in newton.
UNITS: dict[str, tuple[int, int, int]] = {
    "V/V": (0, _V, _V),
    "mV/V": (-3, _V, _V),
    "uV/V": (-6, _V, _V),
    "\u00b5V/V": (-6, _V, _V),
    "m/m": (0, _M, _M),
    "um/m": (-6, _M, _M),
    "\u00b5m/m": (-6, _M, _M),
    "ue": (-6, _M, _M),
    "\u00b5e": (-6, _M, _M),
    "N": (0, _N, 0),
    "kN": (3, _N, 0),
}


def scaling_objects(entry: PdoEntry) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """(0x6131, i) and (0x6132, i) holding the unit and digits of mapped object ``entry``
    where it is an integer AI Input PV (0x7130 or 0x9130 sub i), else None."""
    if entry.index not in PROCESS_VALUES:
        return None
    return (PHYSICAL_UNIT, entry.subindex), (DECIMAL_DIGITS, entry.subindex)


def _fields(code: int) -> tuple[int, int, int]:
    """(power of ten, numerator, denominator) of a CiA 303-2 code; ValueError if unknown."""
    if not 0 <= code <= 0xFFFFFFFF:
        raise ValueError(f"unit code {code} is not an UNSIGNED32")
    power = ((code >> 24) & 0xFF) - (0x100 if code & 0x80000000 else 0)
    num, den = (code >> 16) & 0xFF, (code >> 8) & 0xFF
    if code & 0xFF:
        raise ValueError(f"unit code 0x{code:08X}: bits 7-0 are reserved (0 in CiA 303-2)")
    if power not in _PREFIXES:
        known = ", ".join(f"10^{p}" for p in sorted(_PREFIXES))
        raise ValueError(f"unit code 0x{code:08X}: prefix 10^{power} unknown to rigdaq ({known})")
    for index in (num, den):
        if index not in _SYMBOLS:
            known = ", ".join(f"0x{i:02X} {s or 'dimensionless'}" for i, s in _SYMBOLS.items())
            raise ValueError(
                f"unit code 0x{code:08X}: unit index 0x{index:02X} unknown to rigdaq ({known})"
            )
    return power, num, den


def unit_text(code: int) -> str:
    """The unit a CiA 303-2 code stands for (ValueError naming the code if rigdaq does not
    know its prefix or unit index).

    Examples
    --------
    >>> unit_text(0x03210000), unit_text(0xFD262600), unit_text(0xFA000000)
    ('kN', 'mV/V', 'dimensionless x 10^-6 (uV/V, um/m)')
    """
    power, num, den = _fields(code)
    prefix = _PREFIXES[power]
    if num == den == 0:
        if power == 0:
            return "dimensionless (V/V, m/m)"
        return f"dimensionless x 10^{power} ({prefix}V/V, {prefix}m/m)"
    text = prefix + _SYMBOLS[num]
    return f"{text}/{_SYMBOLS[den] or '1'}" if den else text


def unit_code(unit: str) -> int:
    """The CiA 303-2 code of cell unit ``unit`` (a ratio or strain dimensionless with its
    prefix; ValueError naming the unit if it is none of :data:`UNITS`).

    Examples
    --------
    >>> hex(unit_code("mV/V")), hex(unit_code("um/m")), hex(unit_code("kN"))
    ('0xfd000000', '0xfa000000', '0x3210000')
    """
    if unit not in UNITS:
        raise ValueError(f"unit {unit!r} has no CiA 303-2 code in rigdaq ({', '.join(UNITS)})")
    power, num, den = UNITS[unit]
    if num == den:
        num = den = 0
    return ((power & 0xFF) << 24) | (num << 16) | (den << 8)


def unit_matches(code: int, unit: str) -> bool:
    """Whether CiA 303-2 code ``code`` (from a node) is cell unit ``unit`` (a ratio of like
    units matching both its dimensionless and its written-out code); ValueError for an
    unknown code or unit."""
    power, num, den = _fields(code)
    if unit not in UNITS:
        raise ValueError(f"unit {unit!r} has no CiA 303-2 code in rigdaq ({', '.join(UNITS)})")
    want_power, want_num, want_den = UNITS[unit]
    if power != want_power:
        return False
    if num == den:
        return want_num == want_den and num in (0, want_num)
    return (num, den) == (want_num, want_den)


def digits_of(factor: float) -> int | None:
    """The decimal digits d with ``factor`` = 10^-d (0..255), or None where it is no such
    power of ten."""
    if not factor > 0:
        return None
    d = round(-math.log10(factor))
    return d if 0 <= d <= 255 and math.isclose(factor, 10.0**-d, rel_tol=1e-9) else None


def mismatch(
    entry: PdoEntry, code: int | None, digits: int | None, eds: str = "the EDS"
) -> str | None:
    """What differs between the node's scaling of ``entry`` (its 0x6131 ``code`` and 0x6132
    ``digits``, None where the node does not report one) and the ``Unit`` and ``Factor`` of
    ``eds``: None where they agree, else one line ``the node has ...; EDS has ...``.
    ValueError where the node's code is unknown or the EDS unit has no code."""
    unit_ok = code is None or unit_matches(code, entry.unit)
    digits_ok = digits is None or math.isclose(entry.factor, 10.0**-digits, rel_tol=1e-9)
    if unit_ok and digits_ok:
        return None
    node = [
        "unit not reported" if code is None else f"{unit_text(code)} (0x{code:08X})",
        "digits not reported" if digits is None else f"{digits} digits",
    ]
    want = digits_of(entry.factor)
    want_text = [
        f"{entry.unit} (0x{unit_code(entry.unit):08X})",
        f"factor {entry.factor:g} ("
        + ("not 10^-digits" if want is None else f"{want} digits")
        + ")",
    ]
    return f"the node has {', '.join(node)}; {eds} has {', '.join(want_text)}"


def _known(value: int | str) -> int | None:
    return value if isinstance(value, int) else None


def check(entry: PdoEntry, unit: int | str, digits: int | str, eds: str = "the EDS") -> str:
    """The outcome of the scaling check of ``entry``: ``unit`` and ``digits`` are what the
    node's 0x6131/0x6132 sub i held (an int) or :data:`NOT_IN_EDS` / :data:`NOT_REPORTED`.
    Returns the health record's text (``checked: mV/V, 6 digits``, ``not reported by the
    node``, ``not in the EDS``); ValueError with :func:`mismatch`'s line (naming ``eds``)
    where they differ.
    An entry whose EDS unit is no cell unit (a raw value a two-point scale converts) is not
    compared: the text says what the node has.

    Examples
    --------
    >>> e = PdoEntry(0x9130, 1, "AI_Input_PV_1", 32, 0x04, factor=1e-6, unit="mV/V")
    >>> check(e, 0xFD000000, 6), check(e, NOT_REPORTED, NOT_REPORTED)
    ('checked: mV/V, 6 digits', 'not reported by the node')
    """
    if isinstance(unit, str) and unit == digits:
        return unit
    code, places = _known(unit), _known(digits)
    if entry.unit not in UNITS:
        try:
            node = "unit " + (str(unit) if code is None else unit_text(code))
        except ValueError:
            node = f"unit 0x{code:08X}"
        node += ", " + (f"{places} digits" if places is not None else f"digits {digits}")
        return f"not checked (the EDS gives no cell unit): the node has {node}"
    why = mismatch(entry, code, places, eds)
    if why is not None:
        raise ValueError(why)
    checked = ([entry.unit] if code is not None else []) + (
        [f"{places} digits"] if places is not None else []
    )
    other = ([f"unit {unit}"] if code is None else []) + (
        [f"digits {digits}"] if places is None else []
    )
    return f"checked: {', '.join(checked + other)}" if checked else ", ".join(other)
