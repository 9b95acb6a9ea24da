"""The object dictionary of our emulated drive, built once as canopen objects.

``build()`` is the one source: canopen writes it out as an EDS (``eds_text``, ``write_eds``)
and reads EDS and DCF files back (``load``), ours or a vendor's, so the emulator's
``canopen.LocalNode`` and the host's ``BaseNode402`` agree on every index, type, access,
limit and default because they parse the same text with the same parser.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import canopen
from canopen.objectdictionary import (
    INTEGER8,
    INTEGER16,
    INTEGER32,
    UNSIGNED8,
    UNSIGNED16,
    UNSIGNED32,
    ObjectDictionary,
    ODArray,
    ODRecord,
    ODVariable,
    export_od,
    import_od,
)
from canopen.sdo.base import SdoBase  # the common base of SdoClient and SdoServer; canopen.sdo does not export it

from . import eds_reader, file_check
from .errors import Cia402DictionaryError

__all__ = [
    "ARRAY", "DEVICE_TYPE", "INT32_MAX", "INT32_MIN", "INTEGER8", "INTEGER16", "INTEGER32",
    "OBJECTS", "RECORD", "UNSIGNED8", "UNSIGNED16", "UNSIGNED32", "VAR", "Entry", "ObjectSpec",
    "build", "eds_text", "find_variable", "load", "load_with_notes", "object_dictionary", "sdo_variable", "spec",
    "write_eds",
]

VAR, ARRAY, RECORD = 0x7, 0x8, 0x9

DEVICE_TYPE = 0x00020192  # profile 402 (0x0192), servo drive (additional info 0x0002)
VENDOR_ID = 0x00000000  # unregistered: an emulator, not a product
PRODUCT_CODE = 0x00000402
REVISION = 0x00010000
MODE_BIT_PROFILE_POSITION = 0x01  # 0x6502 bit 0
MODE_BIT_HOMING = 0x20  # 0x6502 bit 5
HOMING_ON_CURRENT_POSITION = 37  # CiA 402 method 37 (35 in older editions)

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1

# The PDO layout the drive boots with; the host maps the same objects itself at start-up.
DEFAULT_RPDO1 = ((0x6040, 0, 16), (0x607A, 0, 32))
DEFAULT_TPDO1 = ((0x6041, 0, 16), (0x6064, 0, 32))


def _variable(index: int, subindex: int, name: str, dtype: int, access: str,
              default: int | str, pdo: bool = False,
              limits: tuple[int, int] | None = None) -> ODVariable:
    var = ODVariable(name, index, subindex)
    var.data_type, var.access_type, var.pdo_mappable = dtype, access, pdo
    # canopen's reader keeps the file's text in `default_raw` (an attribute its type does not
    # declare) and its writer prefers it: how "$NODEID+0x180" survives, resolved per node when
    # read back, and how a negative default does (canopen writes defaults as hex).
    if isinstance(default, str):
        var.default_raw = default  # type: ignore[attr-defined]
        var.relative = True
    else:
        var.default = default
        var.default_raw = f"0x{default:X}" if default >= 0 else str(default)  # type: ignore[attr-defined]
    if limits is not None:
        var.min, var.max = limits
    return var


def _var(od: ObjectDictionary, index: int, name: str, dtype: int, access: str,
         default: int, pdo: bool = False, limits: tuple[int, int] | None = None) -> None:
    od.add_object(_variable(index, 0, name, dtype, access, default, pdo, limits))


def _compound(od: ObjectDictionary, kind: type[ODRecord] | type[ODArray], index: int,
              name: str, subs: list[tuple[int, str, int, str, int | str]],
              mapped: int | None = None) -> None:
    """A record or array; sub 0 counts its entries, or, for a PDO mapping (``mapped``), the
    objects mapped, writable because remapping starts by writing 0 there."""
    obj = kind(name, index)
    if mapped is None:
        count = _variable(index, 0, "Highest sub-index supported", UNSIGNED8, "ro",
                          max(s[0] for s in subs))
    else:
        count = _variable(index, 0, "Number of mapped objects", UNSIGNED8, "rw", mapped)
    obj.add_member(count)
    for sub, sub_name, dtype, access, default in subs:
        obj.add_member(_variable(index, sub, sub_name, dtype, access, default))
    od.add_object(obj)


def _mapping(od: ObjectDictionary, index: int, name: str,
             default: tuple[tuple[int, int, int], ...]) -> None:
    # Eight slots, as many as CiA 301 allows.
    raw = [obj << 16 | sub << 8 | bits for obj, sub, bits in default] + [0] * (8 - len(default))
    _compound(od, ODRecord, index, name,
              [(s, f"Mapped object {s}", UNSIGNED32, "rw", raw[s - 1]) for s in range(1, 9)],
              mapped=len(default))


def _pdo_comm(od: ObjectDictionary, index: int, name: str, cob_base: int,
              event_timer_ms: int) -> None:
    _compound(od, ODRecord, index, name, [
        (1, "COB-ID", UNSIGNED32, "rw", f"$NODEID+0x{cob_base:X}"),
        (2, "Transmission type", UNSIGNED8, "rw", 255),
        (3, "Inhibit time", UNSIGNED16, "rw", 0),
        (5, "Event timer", UNSIGNED16, "rw", event_timer_ms),
    ])


def _device_information(od: ObjectDictionary) -> None:
    info = od.device_information
    info.vendor_name, info.vendor_number = "pointing-stack (emulated)", VENDOR_ID
    info.product_name, info.product_number = "Emulated CiA 402 drive", PRODUCT_CODE
    info.revision_number = REVISION
    info.allowed_baudrates = {125_000, 250_000, 500_000, 1_000_000}
    info.simple_boot_up_master, info.simple_boot_up_slave = False, True
    info.dynamic_channels_supported = False
    info.group_messaging, info.LSS_supported = False, False
    # canopen keeps a read file's [FileInfo] under this attribute and writes it back out.
    setattr(od, "__edsFileInfo", {
        "FileName": "pointing_cia402_drive.eds", "FileVersion": "2", "FileRevision": "0",
        "EDSVersion": "4.0", "Description": "Emulated CiA 402 servo drive of the pointing stack",
        "CreatedBy": "firmware_iface.cia402.od (canopen export)",
    })


def build() -> ObjectDictionary:
    """Our drive's dictionary, fresh (callers may change their copy)."""
    od = ObjectDictionary()
    _device_information(od)
    _var(od, 0x1000, "Device type", UNSIGNED32, "ro", DEVICE_TYPE)
    _var(od, 0x1001, "Error register", UNSIGNED8, "ro", 0, pdo=True)
    _var(od, 0x100C, "Guard time", UNSIGNED16, "rw", 0)
    _var(od, 0x100D, "Life time factor", UNSIGNED8, "rw", 0)
    _compound(od, ODArray, 0x1016, "Consumer heartbeat time",
              [(1, "Consumer heartbeat time 1", UNSIGNED32, "rw", 0)])
    _var(od, 0x1017, "Producer heartbeat time", UNSIGNED16, "rw", 0)
    _compound(od, ODRecord, 0x1018, "Identity object", [
        (1, "Vendor-ID", UNSIGNED32, "ro", VENDOR_ID),
        (2, "Product code", UNSIGNED32, "ro", PRODUCT_CODE),
        (3, "Revision number", UNSIGNED32, "ro", REVISION),
        (4, "Serial number", UNSIGNED32, "ro", 0),
    ])
    _pdo_comm(od, 0x1400, "RPDO1 communication parameter", 0x200, 0)
    _mapping(od, 0x1600, "RPDO1 mapping parameter", DEFAULT_RPDO1)
    _pdo_comm(od, 0x1800, "TPDO1 communication parameter", 0x180, 100)
    _mapping(od, 0x1A00, "TPDO1 mapping parameter", DEFAULT_TPDO1)
    _var(od, 0x603F, "Error code", UNSIGNED16, "ro", 0, pdo=True)
    _var(od, 0x6040, "Controlword", UNSIGNED16, "rw", 0, pdo=True)
    _var(od, 0x6041, "Statusword", UNSIGNED16, "ro", 0, pdo=True)
    _var(od, 0x605A, "Quick stop option code", INTEGER16, "rw", 6, limits=(0, 8))
    _var(od, 0x6060, "Modes of operation", INTEGER8, "rw", 0, pdo=True)
    _var(od, 0x6061, "Modes of operation display", INTEGER8, "ro", 0, pdo=True)
    _var(od, 0x6064, "Position actual value", INTEGER32, "ro", 0, pdo=True)
    _var(od, 0x6065, "Following error window", UNSIGNED32, "rw", 2000)
    _var(od, 0x607A, "Target position", INTEGER32, "rw", 0, pdo=True)
    _var(od, 0x607C, "Home offset", INTEGER32, "rw", 0)
    _compound(od, ODArray, 0x607D, "Software position limit", [
        (1, "Min position limit", INTEGER32, "rw", INT32_MIN),
        (2, "Max position limit", INTEGER32, "rw", INT32_MAX),
    ])
    _var(od, 0x6081, "Profile velocity", UNSIGNED32, "rw", 10000, pdo=True)
    _var(od, 0x6083, "Profile acceleration", UNSIGNED32, "rw", 50000, pdo=True)
    _var(od, 0x6084, "Profile deceleration", UNSIGNED32, "rw", 50000, pdo=True)
    _var(od, 0x6098, "Homing method", INTEGER8, "rw", HOMING_ON_CURRENT_POSITION)
    _compound(od, ODArray, 0x60E3, "Supported homing methods", [
        (1, "1st supported homing method", INTEGER8, "ro", HOMING_ON_CURRENT_POSITION),
        (2, "2nd supported homing method", INTEGER8, "ro", 35),  # the same, in older editions
    ])
    _var(od, 0x6502, "Supported drive modes", UNSIGNED32, "ro",
         MODE_BIT_PROFILE_POSITION | MODE_BIT_HOMING)
    return od


def eds_text(od: ObjectDictionary | None = None) -> str:
    """The EDS (CiA 306) canopen writes for ``od``, ours by default."""
    out = io.StringIO()
    export_od(od if od is not None else build(), out, doc_type="eds")
    return out.getvalue()


def write_eds(path: str | Path, od: ObjectDictionary | None = None) -> Path:
    """Write the EDS where a client (ours or a CANopen tool) can load it."""
    path = Path(path)
    path.write_text(eds_text(od), encoding="ascii")
    return path


class _EdsText(io.StringIO):
    # canopen picks the parser from the file name's suffix, so the in-memory file needs one.
    name = "pointing_cia402_drive.eds"


def object_dictionary(node_id: int) -> ObjectDictionary:
    """Our dictionary as canopen reads its own EDS, with ``$NODEID`` resolved for ``node_id``."""
    return import_od(_EdsText(eds_text()), node_id)


def load(path: str | Path, node_id: int | None = None) -> ObjectDictionary:
    """An EDS or DCF file as canopen reads it, after the lenient reading of ``eds_reader``.

    Raises:
        Cia402DictionaryError: the file cannot be read or served, naming the file (and line).
    """
    return load_with_notes(path, node_id)[0]


def load_with_notes(path: str | Path, node_id: int | None = None) -> tuple[ObjectDictionary, list[str]]:
    """``load``, with what the lenient reading and the field checks put right, one sentence each.

    Raises:
        Cia402DictionaryError: the file cannot be read or served, naming the file (and line).
    """
    try:
        text, findings = _checked_text(Path(path))
    except Cia402DictionaryError as exc:
        raise Cia402DictionaryError(node_id, exc.what) from None
    source = io.StringIO(text.text)
    source.name = text.path.name  # canopen picks its parser by the suffix
    try:
        od = import_od(source, node_id)
    except Exception as exc:  # noqa: BLE001 - canopen's parser raises whatever configparser/int() raise
        raise Cia402DictionaryError(node_id, f"{text.path}: not a readable EDS/DCF file "
                                         f"({type(exc).__name__}: {exc})") from None
    if not len(od):
        raise Cia402DictionaryError(node_id, f"{text.path}: the file defines no objects")
    findings.apply(od)
    return od, text.notes + list(findings.notes)


_CHECKED: dict[tuple[Path, int, int], tuple[eds_reader.EdsText, file_check.Findings]] = {}


def _checked_text(path: Path) -> tuple[eds_reader.EdsText, file_check.Findings]:
    """The lenient reading and the checks of one file, done once per version of it: a drive
    per node id reads the same file, and only canopen's reading depends on the node id."""
    try:
        stat = path.stat()
    except OSError:
        raise Cia402DictionaryError(None, f"{path}: no such EDS/DCF file") from None
    key = (path.resolve(), stat.st_mtime_ns, stat.st_size)
    if key not in _CHECKED:
        text = eds_reader.read(path)
        _CHECKED[key] = (text, file_check.check(text, None))
    return _CHECKED[key]


def find_variable(od: ObjectDictionary, index: int, subindex: int = 0) -> ODVariable | None:
    """The variable the dictionary really defines at index:subindex, else None.

    canopen's ``ODArray`` invents any sub-index 1..255 from its first entry when asked
    (``get``, ``in``); a drive has only the sub-indices its file lists.
    """
    obj = od.get(index)
    if isinstance(obj, ODVariable):
        return obj if subindex == 0 else None
    if isinstance(obj, (ODRecord, ODArray)):
        return obj.subindices.get(subindex)
    return None


def sdo_variable(sdo: SdoBase, index: int, subindex: int = 0) -> canopen.sdo.SdoVariable:
    """The SDO accessor of one variable, whether the object is a plain variable or compound."""
    obj = sdo[index]
    if isinstance(obj, (canopen.sdo.SdoRecord, canopen.sdo.SdoArray)):
        return obj[subindex]
    return obj


# -- a plain view of our dictionary, for tools that walk it (benchmarks/fuzz_decoders.py) ----

@dataclass(frozen=True)
class Entry:
    """One variable: an object of its own (sub 0) or one sub-index of an array or record."""

    subindex: int
    name: str
    data_type: int
    access: str  # "ro", "rw", "wo" or "const", as EDS spells them
    default: int | str
    pdo_mappable: bool = False


@dataclass(frozen=True)
class ObjectSpec:
    index: int
    name: str
    object_type: int
    entries: tuple[Entry, ...]


def _entry(var: ODVariable) -> Entry:
    default = getattr(var, "default_raw", None) if var.relative else var.default
    return Entry(var.subindex, var.name, var.data_type or 0, var.access_type,
                 default if default is not None else 0, var.pdo_mappable)


def _view(od: ObjectDictionary) -> tuple[ObjectSpec, ...]:
    specs = []
    for index in sorted(od.indices):
        obj = od.indices[index]
        if isinstance(obj, ODVariable):
            specs.append(ObjectSpec(index, obj.name, VAR, (_entry(obj),)))
        else:
            kind = ARRAY if isinstance(obj, ODArray) else RECORD
            subs = tuple(_entry(obj.subindices[s]) for s in sorted(obj.subindices))
            specs.append(ObjectSpec(index, obj.name, kind, subs))
    return tuple(specs)


OBJECTS: tuple[ObjectSpec, ...] = _view(build())


def spec(index: int) -> ObjectSpec:
    for obj in OBJECTS:
        if obj.index == index:
            return obj
    raise KeyError(f"0x{index:04X} is not in the emulated drive's object dictionary")
