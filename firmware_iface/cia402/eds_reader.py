"""A lenient reading of vendors' EDS and DCF files (CiA 306), before canopen parses them.

canopen reads a file strictly: keys are case-sensitive (``[Comments] lines=0`` is refused
for want of ``Lines``), the text must be UTF-8, a number with leading zeros is no number, and
a duplicated key or section stops the whole file. Real vendors' files have all of these. So
each line is put into the form CiA 306 spells, keeping line numbers one for one:

* section names: object sections as ``[1A00]`` / ``[1A00sub3]``, the named ones
  (``[FileInfo]``, ``[Comments]``...) as the standard spells them;
* keys in the standard's spelling (``datatype`` -> ``DataType``), whatever their case;
* values without an inline comment (``0x3ED ; prevent homing``), numbers in a base canopen
  reads (``0010`` -> ``10``, ``0x0A`` kept), access types in lower case;
* text decoded as UTF-8, else Windows-1252, else Latin-1 (said in ``notes``);
* ``[Comments] Lines`` set to the number of ``LineN`` entries the file really has.

What cannot be read, a line that is neither a section, a key nor a comment, or a section
or key given twice with different contents, is refused naming the file, the line and why.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from .errors import Cia402DictionaryError

_NAMED_SECTIONS = ("FileInfo", "DeviceInfo", "DummyUsage", "Comments", "MandatoryObjects",
                   "OptionalObjects", "ManufacturerObjects", "DeviceComissioning", "DynamicChannels",
                   "Tools", "SupportedModules")
_KEYS = ("ParameterName", "ObjectType", "DataType", "AccessType", "DefaultValue", "PDOMapping",
         "LowLimit", "HighLimit", "SubNumber", "CompactSubObj", "ObjFlags", "ParameterValue",
         "StorageLocation", "Denotation", "NrOfEntries", "Lines", "SupportedObjects", "VendorName",
         "VendorNumber", "ProductName", "ProductNumber", "RevisionNumber", "OrderCode",
         "SimpleBootUpMaster", "SimpleBootUpSlave", "Granularity", "DynamicChannelsSupported",
         "GroupMessaging", "NrOfRXPDO", "NrOfTXPDO", "LSS_Supported", "CompactPDO", "NodeID",
         "Baudrate", "FileName", "FileVersion", "FileRevision", "EDSVersion", "Description",
         "CreationTime", "CreationDate", "CreatedBy", "ModificationTime", "ModificationDate",
         "ModifiedBy")
_KEY_SPELLING = {k.lower(): k for k in _KEYS}
# Keys whose value is one number (or $NODEID plus one): a base canopen's int(x, 0) reads.
_NUMERIC_KEYS = {"ObjectType", "DataType", "PDOMapping", "SubNumber", "CompactSubObj", "ObjFlags",
                 "NrOfEntries", "Lines", "SupportedObjects", "LowLimit", "HighLimit", "DefaultValue",
                 "ParameterValue"}
_OBJECT_SECTION = re.compile(r"^([0-9a-fA-F]{4})(?:sub([0-9a-fA-F]{1,2}))?$", re.IGNORECASE)
_OBJECT_NAME_SECTION = re.compile(r"^([0-9a-fA-F]{4})name$", re.IGNORECASE)
_DECIMAL_WITH_ZEROS = re.compile(r"^([+-]?)0+(\d+)$")
_LINE_KEY = re.compile(r"^line(\d+)$", re.IGNORECASE)
_ENCODINGS = ("utf-8", "cp1252", "latin-1")


@dataclass
class EdsText:
    """A file's text in the form canopen reads, with the line each section starts on and
    what was put right on the way (``notes``, one sentence each)."""

    path: Path
    text: str
    section_lines: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def where(self, section: str) -> str:
        """``file:line`` of a section, for messages."""
        return f"{self.path}:{self.section_lines.get(section, 0)}"


def _refuse(path: Path, line: int, why: str) -> Cia402DictionaryError:
    return Cia402DictionaryError(None, f"{path}:{line}: {why}")


def _decode(path: Path, raw: bytes, notes: list[str]) -> str:
    for encoding in _ENCODINGS:
        try:
            text = raw.decode(encoding)
        except UnicodeDecodeError:
            continue
        if encoding != "utf-8":
            notes.append(f"text read as {encoding} (not UTF-8)")
        return text.lstrip("\ufeff")
    raise AssertionError("latin-1 decodes every byte")  # pragma: no cover


def _section_name(name: str) -> str:
    match = _OBJECT_SECTION.match(name)
    if match is not None:
        index, sub = match.groups()
        return f"{index.upper()}" + (f"sub{sub.upper()}" if sub is not None else "")
    match = _OBJECT_NAME_SECTION.match(name)
    if match is not None:
        return f"{match.group(1).upper()}Name"
    for known in _NAMED_SECTIONS:
        if name.lower() == known.lower():
            return known
    return name


def _key_name(key: str) -> str:
    line = _LINE_KEY.match(key)
    if line is not None:
        return f"Line{int(line.group(1))}"
    return _KEY_SPELLING.get(key.lower(), key)


def _value(key: str, value: str) -> tuple[str, bool, bool]:
    """The value as canopen reads it, whether an inline comment was cut and whether a number
    was rewritten."""
    cut = False
    # canopen strips an inline comment only after whitespace; CiA 306 has none, so any
    # ';' outside a name or description ends the value.
    if key not in ("ParameterName", "Description", "Denotation") and ";" in value:
        value, cut = value.split(";", 1)[0], True
    value = value.strip()
    if key == "AccessType":
        return value.lower(), cut, False
    if key in _NUMERIC_KEYS:
        zeros = _DECIMAL_WITH_ZEROS.match(value)
        if zeros is not None and zeros.group(2) != value:
            return zeros.group(1) + zeros.group(2), cut, True
    return value, cut, False


class _Reading:
    """One pass over a file's lines."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.notes: list[str] = []
        self.out: list[str] = []
        self.sections: dict[str, int] = {}
        self.keys: dict[str, dict[str, tuple[int, str]]] = {}
        self.current: str | None = None
        self.repeated = False
        self.counts = {"case": 0, "comment": 0, "number": 0}

    def section(self, number: int, header: str) -> None:
        if not header.endswith("]"):
            raise _refuse(self.path, number, f"section header without its closing ']': {header!r}")
        given = header[1:-1].strip()
        name = _section_name(given)
        self.counts["case"] += name != given
        self.repeated = name in self.sections
        if self.repeated:
            # Read either way only if it agrees with the first: checked key by key.
            self.notes.append(f"section [{name}] given again at line {number} (first at line "
                              f"{self.sections[name]})")
            self.out.append("")
        else:
            self.sections[name] = number
            self.keys[name] = {}
            self.out.append(f"[{name}]")
        self.current = name

    def entry(self, number: int, stripped: str) -> None:
        if "=" not in stripped:
            raise _refuse(self.path, number, f"neither a section, a key = value nor a comment: {stripped!r}")
        if self.current is None:
            raise _refuse(self.path, number, "a key before the first section")
        given_key, given_value = stripped.split("=", 1)
        key = _key_name(given_key.strip())
        value, cut, renumbered = _value(key, given_value)
        self.counts["case"] += key != given_key.strip()
        self.counts["comment"] += cut
        self.counts["number"] += renumbered
        seen = self.keys[self.current].get(key)
        if seen is not None:
            if seen[1] != value:
                raise _refuse(self.path, number, f"[{self.current}] {key} = {value} contradicts "
                                                 f"{key} = {seen[1]} at line {seen[0]}")
            self.out.append("")
            return
        if self.repeated:
            raise _refuse(self.path, number, f"[{self.current}] repeated with {key}, which its first "
                                             f"appearance (line {self.sections[self.current]}) lacks")
        self.keys[self.current][key] = (number, value)
        self.out.append(f"{key}={value}")

    def comments(self) -> None:
        """canopen needs ``Lines`` to match the ``LineN`` keys; comments are never needed, so
        a section that does not hold together is set aside (renamed), not refused."""
        if "Comments" not in self.keys:
            return
        entries = self.keys["Comments"]
        numbered = sorted(int(k[4:]) for k in entries if _LINE_KEY.match(k))
        declared = entries.get("Lines")
        if declared is not None and declared[1].isdigit() and int(declared[1]) == len(numbered) \
                and numbered == list(range(1, len(numbered) + 1)):
            return
        if numbered == list(range(1, len(numbered) + 1)) and declared is not None:
            self.out[declared[0] - 1] = f"Lines={len(numbered)}"
            self.notes.append(f"[Comments] Lines = {declared[1]} with {len(numbered)} lines given: "
                              f"{len(numbered)} used")
            return
        self.out[self.sections["Comments"] - 1] = "[Comments not read]"
        self.notes.append("[Comments] set aside (its Lines and LineN keys do not agree)")

    def finish(self) -> None:
        self.comments()
        texts = {"case": "section or key names in another case than CiA 306's",
                 "comment": "values with an inline comment", "number": "numbers written with leading zeros"}
        for what, count in self.counts.items():
            if count:
                self.notes.append(f"{count} {texts[what]}")


def read(path: str | Path) -> EdsText:
    """The file at ``path`` in canopen's form.

    Raises:
        Cia402DictionaryError: no such file, or a line that cannot be read, naming file and line.
    """
    path = Path(path)
    if not path.is_file():
        raise Cia402DictionaryError(None, f"{path}: no such EDS/DCF file")
    reading = _Reading(path)
    for number, line in enumerate(_decode(path, path.read_bytes(), reading.notes).splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped[0] in ";#":
            reading.out.append("")
        elif stripped.startswith("["):
            reading.section(number, stripped)
        else:
            reading.entry(number, stripped)
    reading.finish()
    return EdsText(path, "\n".join(reading.out) + "\n", reading.sections, reading.notes)
