"""What canopen's EDS reader lets through, checked on the file's own text.

canopen reads an unknown DataType as DOMAIN (with a log line), a DefaultValue it cannot parse
as no default at all, and a hexadecimal default of a signed object as the unsigned number
its digits spell. A drive served from such a file then fails far from its cause (an abort
code at bring-up, a dead emulator thread). So every variable of a file is checked here
against CiA 301's data types, its own LowLimit and HighLimit, and, for the objects the
client reads and writes as numbers, CiA 402's integer types; a refusal names the file, the
section and the field. Signed defaults written in hex are read as the two's complement they
are (0x88CA6C00 for an INTEGER32 is -2000000000). The text checked is the one the lenient
reading (``eds_reader``) made, so a refusal names the file and the line of the section.

Objects the client never reads or writes as numbers (a vendor's own, a PDO it does not use)
cannot stop a drive: a limit outside the object's type is taken as the type's bound, limits
that contradict each other or a default outside them are dropped, each said in the notes
``check`` returns.
"""

from __future__ import annotations

import configparser
import re
from dataclasses import dataclass

from canopen.objectdictionary import ObjectDictionary, ODVariable

from .eds_reader import EdsText
from .errors import Cia402DictionaryError

# CiA 301's basic data types: code -> (name, bits, signed); 0 bits: not an integer.
TYPES: dict[int, tuple[str, int, bool]] = {
    0x01: ("BOOLEAN", 1, False), 0x02: ("INTEGER8", 8, True), 0x03: ("INTEGER16", 16, True),
    0x04: ("INTEGER32", 32, True), 0x05: ("UNSIGNED8", 8, False), 0x06: ("UNSIGNED16", 16, False),
    0x07: ("UNSIGNED32", 32, False), 0x08: ("REAL32", 0, True), 0x09: ("VISIBLE_STRING", 0, False),
    0x0A: ("OCTET_STRING", 0, False), 0x0B: ("UNICODE_STRING", 0, False), 0x0C: ("TIME_OF_DAY", 0, False),
    0x0D: ("TIME_DIFFERENCE", 0, False), 0x0F: ("DOMAIN", 0, False), 0x10: ("INTEGER24", 24, True),
    0x11: ("REAL64", 0, True), 0x12: ("INTEGER40", 40, True), 0x13: ("INTEGER48", 48, True),
    0x14: ("INTEGER56", 56, True), 0x15: ("INTEGER64", 64, True), 0x16: ("UNSIGNED24", 24, False),
    0x18: ("UNSIGNED40", 40, False), 0x19: ("UNSIGNED48", 48, False), 0x1A: ("UNSIGNED56", 56, False),
    0x1B: ("UNSIGNED64", 64, False),
}
# Objects the client reads or writes as numbers (CiA 301 communication, CiA 402 drive profile).
NUMERIC = {0x1016, 0x1017, 0x1018, 0x6040, 0x6041, 0x605A, 0x6060, 0x6061, 0x6064, 0x607A, 0x607C, 0x607D,
           0x6081, 0x6083, 0x6084, 0x6098, 0x6502}
SECTION = re.compile(r"^([0-9a-fA-F]{4})(?:sub([0-9a-fA-F]{1,2}))?$")


@dataclass(frozen=True)
class _Field:
    section: str
    index: int
    subindex: int


@dataclass(frozen=True)
class Findings:
    """What checking a file found: signed defaults to put right (by index, subindex), objects
    whose limits and default are left out, and the notes saying so."""

    defaults: dict[tuple[int, int], int]
    dropped: tuple[tuple[int, int], ...]
    notes: tuple[str, ...]

    def apply(self, od: ObjectDictionary) -> None:
        """Put them right in ``od`` (canopen's reading of the same text)."""
        for (index, sub), default in self.defaults.items():
            var = _variable(od, _Field("", index, sub))
            if var is not None:
                var.default = default
        for index, sub in self.dropped:
            var = _variable(od, _Field("", index, sub))
            if var is not None:
                var.min = var.max = var.default = None


def check(text: EdsText, node_id: int | None) -> Findings:
    """Check every variable of ``text``: signed hex defaults, limits and defaults of the
    objects the client uses; what is put right is in the findings, to ``apply`` to the
    dictionary canopen reads from the same text.

    Raises:
        Cia402DictionaryError: naming the file, line, section and field of the first variable
            the client uses that cannot be served as the file says.
    """
    parser = configparser.RawConfigParser(strict=False, interpolation=None)
    defaults: dict[tuple[int, int], int] = {}
    dropped: list[tuple[int, int]] = []
    notes: list[str] = []
    try:
        parser.read_string(text.text)
    except configparser.Error:
        return Findings(defaults, (), ())  # canopen read it; what it reads is what it checked
    for section in parser.sections():
        match = SECTION.match(section.strip())
        if match is None or int(match.group(1), 16) < 0x1000:
            continue  # comments, device info, data type definitions
        values = parser[section]
        if "datatype" not in values:
            continue  # an array's or record's own section: its sub-indices carry the types
        where = _Field(section, int(match.group(1), 16), int(match.group(2) or "0", 16))
        try:
            default = _checked(where, values)
        except ValueError as exc:
            if where.index in NUMERIC:
                raise Cia402DictionaryError(node_id, f"{text.where(section)}: [{section}] {exc}") from None
            notes.append(f"[{section}] (line {text.section_lines.get(section, 0)}) {exc}: "
                         "its limits and default left out")
            dropped.append((where.index, where.subindex))
            continue
        if default is not None:
            defaults[(where.index, where.subindex)] = default
    return Findings(defaults, tuple(dropped), tuple(notes))


def _checked(where: _Field, values: configparser.SectionProxy) -> int | None:
    """The variable's default when it is an integer to be put right in canopen's reading
    (a signed one written in hex), else None. ValueError says the field and the problem."""
    code = _number(values["datatype"], "DataType")
    if code not in TYPES:
        raise ValueError(f"DataType = {values['datatype']}: not a CiA 301 data type")
    name, bits, signed = TYPES[code]
    if where.index in NUMERIC and not bits:
        raise ValueError(f"DataType = {name}: CiA 402 and 301 define 0x{where.index:04X} as an integer")
    if not bits:
        return None
    low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    lo, hi = _limits(values, bits, signed, (low, high), name)
    default = _integer(values, "defaultvalue", bits, signed, (lo, hi), name)
    return default if default is not None and signed and default < 0 else None


def _limits(values: configparser.SectionProxy, bits: int, signed: bool, full: tuple[int, int],
            type_name: str) -> tuple[int, int]:
    """LowLimit and HighLimit (the type's range where absent). Vendors write a signed object's
    limits in hex as bit patterns, and 0x00..0xFF of an INTEGER8 (a Faulhaber file's 0x6061)
    means every pattern: the whole range, not the inverted [0, -1]."""
    limits = [_integer(values, key, bits, signed, full, type_name) for key in ("lowlimit", "highlimit")]
    lo = full[0] if limits[0] is None else limits[0]
    hi = full[1] if limits[1] is None else limits[1]
    if lo > hi and signed and [_number(values[k], k) for k in ("lowlimit", "highlimit")] == [0, (1 << bits) - 1]:
        return full
    if lo > hi:
        raise ValueError(f"LowLimit {values.get('lowlimit')} is above HighLimit {values.get('highlimit')} "
                         f"({type_name})")
    return lo, hi


def _integer(values: configparser.SectionProxy, key: str, bits: int, signed: bool, allowed: tuple[int, int],
             type_name: str) -> int | None:
    """An integer field of the section, read as the type says (hex of a signed type as two's
    complement); None where it is absent, empty or relative to the node id."""
    text = values.get(key, "").strip()
    if not text or "$NODEID" in text.upper():
        return None
    field = {"lowlimit": "LowLimit", "highlimit": "HighLimit", "defaultvalue": "DefaultValue"}[key]
    value = _number(text, field)
    if signed and text.lower().lstrip("+").startswith("0x") and value >= 1 << (bits - 1) and value < 1 << bits:
        value -= 1 << bits  # written as the bits it is stored in
    if not allowed[0] <= value <= allowed[1]:
        raise ValueError(f"{field} = {text}: outside [{allowed[0]}, {allowed[1]}] ({type_name} and the file's limits)")
    return value


def _number(text: str, field: str) -> int:
    try:
        return int(text.strip(), 0)
    except ValueError:
        try:
            return int(text.strip(), 10)  # decimal with leading zeros, which base 0 refuses
        except ValueError:
            raise ValueError(f"{field} = {text.strip()}: not a number") from None


def _variable(od: ObjectDictionary, where: _Field) -> ODVariable | None:
    obj = od.get(where.index)
    if isinstance(obj, ODVariable):
        return obj if where.subindex == 0 else None
    return None if obj is None else getattr(obj, "subindices", {}).get(where.subindex)


