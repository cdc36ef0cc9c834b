"""EDS and DCF files (CiA 306) read as canopen object dictionaries, checked before canopen.

:func:`eds_text` reads the file once (UTF-8, else cp1252, else Latin-1);
:func:`eds_object_dictionary` parses it as canopen's reader does, refusing first, with the file,
section and key, what canopen would fail on or read wrong (a malformed INI line, a misspelt
integer key, a sub-entry before its object, a missing comment line, an incomplete or
over-long TPDO mapping). :mod:`rigdaq.canmodel.pdo` reads the TPDO mappings from the result.
"""

from __future__ import annotations

import configparser
import io
import re
from pathlib import Path
from typing import Any

from rigdaq.errors import ConfigError
from rigdaq.fileio import read_bytes

__all__ = ["EDS_ENCODINGS", "eds_error", "eds_object_dictionary", "eds_text", "od_value"]


def od_value(od: Any, index: int, sub: int | None = None) -> int | None:
    """The value an EDS/DCF gives object ``index`` (sub ``sub``): its ``ParameterValue``,
    else its ``DefaultValue``; None where the file gives neither (nor an integer) or lacks the
    object."""
    var = od.get(index)
    if sub is not None:
        var = var.get(sub) if var is not None and hasattr(var, "subindices") else None
    if var is None or not hasattr(var, "default"):
        return None
    value = var.value if var.value is not None else var.default
    return int(value) if isinstance(value, int) else None


#: The encodings an EDS/DCF is read in, in order (CiA 306 names none; Windows tools write
#: cp1252): the first that decodes its bytes. Latin-1 decodes any byte.
EDS_ENCODINGS = ("utf-8", "cp1252", "latin-1")

#: Keys canopen's EDS reader parses as integers, by section (``objects``: every object
#: section): the base it reads them in (0: decimal without leading zeros, or ``0x`` hex).
_INTEGER_KEYS = {
    "DeviceInfo": (
        0,
        (
            "VendorNumber",
            "ProductNumber",
            "RevisionNumber",
            "SimpleBootUpMaster",
            "SimpleBootUpSlave",
            "Granularity",
            "DynamicChannelsSupported",
            "GroupMessaging",
            "NrOfRXPDO",
            "NrOfTXPDO",
            "LSS_Supported",
            *(f"BaudRate_{r}" for r in (10, 20, 50, 125, 250, 500, 800, 1000)),
        ),
    ),
    "Comments": (0, ("Lines",)),
    "DummyUsage": (10, tuple(f"Dummy{i:04d}" for i in range(1, 8))),
    "objects": (0, ("ObjectType", "DataType", "PDOMapping", "SubNumber", "CompactSubObj")),
}
#: the object types whose sub-entries canopen reads: DOMAIN, VAR, ARRAY, RECORD
_OBJECT_TYPES = (0x2, 0x7, 0x8, 0x9)
_OBJECT = re.compile(r"^([0-9A-Fa-f]{4})(?:[Ss]ub([0-9A-Fa-f]+))?$")
_INTEGER = {
    0: "an integer (decimal without leading zeros, or 0x hexadecimal), as canopen reads it",
    10: "a decimal integer, as canopen reads it",
}


def eds_text(eds: Path) -> tuple[str, str]:
    """The text of EDS/DCF file ``eds``, read once, and the encoding it was read in: the first
    of :data:`EDS_ENCODINGS` that decodes its bytes (a UTF-8 byte order mark dropped);
    ConfigError naming the file where it cannot be read (or is no regular file of at most
    :data:`~rigdaq.fileio.MAX_FILE_BYTES`)."""
    data = read_bytes(eds)
    for encoding in EDS_ENCODINGS:
        try:
            return data.decode(encoding).removeprefix("\ufeff"), encoding
        except UnicodeDecodeError:
            continue
    raise AssertionError("Latin-1 decodes any byte")  # pragma: no cover


def _sections(eds: Path, text: str) -> configparser.RawConfigParser:
    """``text`` parsed as canopen's EDS reader parses it; ConfigError naming the file, line,
    section and key where it is no INI file canopen reads, or lacks or misspells what canopen
    needs (CiA 306: ``[DeviceInfo]``, ``[Comments]`` ``Line1..LineN``, integer keys)."""
    sections = _ini(eds, text)
    if not sections.has_section("DeviceInfo"):
        raise ConfigError(
            eds, "[DeviceInfo]", "missing", "an EDS file with its [DeviceInfo] (CiA 306)"
        )
    _check_objects(eds, sections)
    _check_comments(eds, sections)
    return sections


def _ini(eds: Path, text: str) -> configparser.RawConfigParser:
    """``text`` read as the INI file canopen reads (keys keep their case, ``;`` comments);
    ConfigError naming the line that is no section, key or value line, or says one twice."""
    sections = configparser.RawConfigParser(inline_comment_prefixes=(";",))
    sections.optionxform = str  # type: ignore[assignment,method-assign]  # canopen's: keys keep case
    try:
        sections.read_string(text, source=eds.name)
    except configparser.MissingSectionHeaderError as exc:
        raise ConfigError(
            eds, f"line {exc.lineno}", exc.line.strip(), "a [SECTION] line before any key (CiA 306)"
        ) from None
    except configparser.ParsingError as exc:
        line, got = exc.errors[0]
        raise ConfigError(eds, f"line {line}", got, "a KEY=VALUE line (CiA 306)") from None
    except (configparser.DuplicateSectionError, configparser.DuplicateOptionError) as exc:
        option = getattr(exc, "option", None)
        raise ConfigError(
            eds,
            f"line {exc.lineno}",
            f"[{exc.section}]" + (f" {option}" if option else "") + " again",
            "each section, and each key of a section, once (CiA 306)",
        ) from None
    except configparser.Error as exc:  # pragma: no cover - no other error of a read
        raise ConfigError(eds, "", str(exc), "an EDS file (CiA 306)") from None
    return sections


def _check_objects(eds: Path, sections: configparser.RawConfigParser) -> None:
    """Every integer key canopen parses an integer it reads, and each sub-entry after its
    object, of an object type canopen reads sub-entries of; ConfigError naming the section."""
    kinds: dict[int, int] = {}  # the object type of each object given so far
    for section in sections.sections():
        match = _OBJECT.match(section)
        base, keys = _INTEGER_KEYS.get("objects" if match else section, (0, ()))
        for key in (k for k in keys if sections.has_option(section, k)):
            value = sections.get(section, key)
            try:
                int(value, base)
            except ValueError:
                raise ConfigError(eds, f"[{section}] {key}", value, _INTEGER[base]) from None
        if match is None:
            continue
        index = int(match[1], 16)
        if match[2] is None:
            kinds[index] = int(sections.get(section, "ObjectType", fallback="7"), 0)
        elif kinds.get(index) not in _OBJECT_TYPES:
            raise ConfigError(
                eds,
                f"[{section}]",
                f"[{match[1]}] not given before it"
                if index not in kinds
                else f"[{match[1]}] ObjectType=0x{kinds[index]:X}",
                f"a sub-entry of an object given before it, of ObjectType "
                f"{', '.join(f'0x{t:X}' for t in _OBJECT_TYPES)} (canopen reads no other)",
            )


def _check_comments(eds: Path, sections: configparser.RawConfigParser) -> None:
    """``[Comments]`` with each of ``Line1..LineN`` its ``Lines=N`` says, as canopen reads
    them (keys as written, case and all); ConfigError naming the missing line."""
    if not sections.has_option("Comments", "Lines"):
        return
    lines = int(sections.get("Comments", "Lines"), 0)
    for n in range(1, lines + 1):
        if not sections.has_option("Comments", f"Line{n}"):
            has = [k for k in sections.options("Comments") if k.lower() == f"line{n}"]
            raise ConfigError(
                eds,
                f"[Comments] Line{n}",
                "missing" + (f" (the file has {has[0]})" if has else ""),
                f"Line1..Line{lines} as its Lines={lines} says (canopen reads keys as "
                "written, case and all)",
            )


def eds_error(eds: Path, exc: Exception) -> ConfigError:
    """What canopen's error reading ``eds`` means: the section and key it missed where it
    says, else its own words and what rigdaq expected."""
    if isinstance(exc, configparser.NoOptionError):
        return ConfigError(
            eds, f"[{exc.section}] {exc.option}", "missing", "the key (CiA 306, case as written)"
        )
    if isinstance(exc, configparser.NoSectionError):
        return ConfigError(eds, f"[{exc.section}]", "missing", "the section (CiA 306)")
    return ConfigError(
        eds,
        "",
        f"{type(exc).__name__}: {exc}",
        "an EDS/DCF file canopen's reader accepts (CiA 306)",
    )


def _value(od: Any, index: int, sub: int, what: str, eds: Path, compact: set[int]) -> int:
    """Object ``index`` sub ``sub`` as :func:`od_value` reads it; ConfigError naming the
    file's section where it has none (``what``: what the value is; ``compact``: the objects
    the file gives as ``CompactSubObj``)."""
    value = od_value(od, index, sub)
    if value is None:
        raise ConfigError(
            eds,
            f"[{index:04X}sub{sub:X}]",
            "no integer DefaultValue or ParameterValue",
            f"{what}: a [{index:04X}sub{sub:X}] section with its DefaultValue"
            + (" (canopen reads no CompactSubObj values)" if index in compact else ""),
        )
    return value


def _mapped(od: Any, index: int, sub: int) -> Any:
    """The object ``index`` sub ``sub`` of ``od`` as canopen maps it; None where it has none."""
    obj = od.get(index)
    if obj is not None and hasattr(obj, "subindices"):
        try:
            obj = obj[sub]
        except KeyError:
            return None
    return obj


#: (communication, mapping) parameter objects of PDO 1: RPDOs, TPDOs (CiA 301)
_PDO_OBJECTS = ((0x1400, 0x1600), (0x1800, 0x1A00))


def _check_mapping(eds: Path, od: Any, compact: set[int]) -> None:
    """The TPDO parameters of ``od`` complete, as canopen's ``read(from_od=True)`` needs them
    (a COB-ID, transmission type and count of mapped objects, each mapped object's entry; the
    mapping object of each RPDO and TPDO canopen's node looks for) and
    each enabled TPDO mapping objects the file describes, at most 64 bits, each object once:
    ConfigError naming the file and section, where canopen would fail or leave objects out
    (the frame's other objects then decoded from the wrong bits)."""
    for n, (com, mapping) in ((n, p) for n in range(512) for p in _PDO_OBJECTS):
        pdo = f"{'T' if com >= 0x1800 else 'R'}PDO{n + 1}"
        if com + n in od and mapping + n not in od:
            raise ConfigError(
                eds,
                f"[{mapping + n:04X}]",
                "missing",
                f"the mapping of {pdo}, whose communication parameters [{com + n:04X}] it gives",
            )
    for n in range(512):
        com, mapping = 0x1800 + n, 0x1A00 + n
        if com not in od:
            continue
        tpdo = f"TPDO{n + 1}"
        cob_id = _value(od, com, 1, f"the COB-ID of {tpdo}", eds, compact)
        _value(od, com, 2, f"the transmission type of {tpdo}", eds, compact)
        count = _value(od, mapping, 0, f"the number of objects {tpdo} maps", eds, compact)
        bits, seen = 0, set()
        for sub in range(1, count + 1):
            value = _value(od, mapping, sub, f"object {sub} that {tpdo} maps", eds, compact)
            index, subindex, size = value >> 16, (value >> 8) & 0xFF, value & 0x7F
            if cob_id & 0x80000000 or not (index and size):
                continue  # a disabled TPDO; an empty entry canopen skips
            key = f"[{mapping:04X}sub{sub:X}]"
            if _mapped(od, index, subindex) is None:
                raise ConfigError(
                    eds,
                    key,
                    f"0x{value:08X}, object 0x{index:04X}sub{subindex}",
                    f"an object the file describes, mapped by enabled {tpdo}",
                )
            if (index, subindex) in seen:
                raise ConfigError(
                    eds, key, f"0x{value:08X}", f"each object once in {tpdo}, which maps it twice"
                )
            seen.add((index, subindex))
            bits += size
        if bits > 64:
            raise ConfigError(
                eds,
                f"[{mapping:04X}]",
                f"{bits} bits mapped",
                f"at most 64 bits in {tpdo} (8 data bytes of a CAN frame)",
            )


def eds_object_dictionary(text: str, eds: Path, node_id: int) -> Any:
    """canopen's object dictionary of EDS/DCF text ``text`` (of file ``eds``, as
    :func:`eds_text` read it) for node ``node_id``, its TPDO parameters checked
    (:func:`_check_mapping`); ConfigError naming the file and, where it can, the section and key
    rigdaq expected, where canopen cannot read it."""
    import canopen

    sections = _sections(eds, text)
    compact = {
        int(m[1], 16)
        for m in map(_OBJECT.match, sections.sections())
        if m and m[2] is None and sections.has_option(m[0], "CompactSubObj")
    }
    source = io.StringIO(text)
    source.name = "od.eds"  # canopen picks its EDS/DCF reader by the name
    try:
        od = canopen.import_od(source, node_id)
    except Exception as exc:  # whatever canopen raises of a file it cannot read
        raise eds_error(eds, exc) from exc
    _check_mapping(eds, od, compact)
    return od
