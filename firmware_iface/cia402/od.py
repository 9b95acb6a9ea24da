"""The object dictionary of our emulated drive, kept as data and exported as an EDS file.

The same EDS text is what the emulator's ``canopen.LocalNode`` and the host's
``BaseNode402`` load, so both sides agree on every index, type and default by construction.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import canopen
from canopen.sdo.base import SdoBase  # the common base of SdoClient and SdoServer; canopen.sdo does not export it

# CiA 301 data type codes used below.
INTEGER8, INTEGER16, INTEGER32 = 0x0002, 0x0003, 0x0004
UNSIGNED8, UNSIGNED16, UNSIGNED32 = 0x0005, 0x0006, 0x0007

VAR, ARRAY, RECORD = 0x7, 0x8, 0x9

DEVICE_TYPE = 0x00020192  # profile 402 (0x0192), servo drive (additional info 0x0002)
VENDOR_ID = 0x00000000  # unregistered: an emulator, not a product
PRODUCT_CODE = 0x00000402
REVISION = 0x00010000
SUPPORTED_MODES_PP_ONLY = 0x00000001  # 0x6502 bit 0: profile position

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1

# The PDO layout the drive boots with; the host maps the same objects itself at start-up.
DEFAULT_RPDO1 = ((0x6040, 0, 16), (0x607A, 0, 32))
DEFAULT_TPDO1 = ((0x6041, 0, 16), (0x6064, 0, 32))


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


def _var(index: int, name: str, dtype: int, access: str, default: int | str,
         pdo: bool = False) -> ObjectSpec:
    return ObjectSpec(index, name, VAR, (Entry(0, name, dtype, access, default, pdo),))


def _compound(index: int, name: str, object_type: int, subs: tuple[Entry, ...]) -> ObjectSpec:
    highest = max(e.subindex for e in subs)
    count = Entry(0, "Highest sub-index supported", UNSIGNED8, "ro", highest)
    return ObjectSpec(index, name, object_type, (count, *subs))


def _mapping(index: int, name: str, default: tuple[tuple[int, int, int], ...]) -> ObjectSpec:
    # Eight slots as CiA 301 allows; sub 0 (the number of mapped objects) is writable
    # because remapping starts by writing 0 there.
    slots = [Entry(s, f"Mapped object {s}", UNSIGNED32, "rw", 0) for s in range(1, 9)]
    for s, (obj, sub, bits) in enumerate(default, start=1):
        slots[s - 1] = Entry(s, f"Mapped object {s}", UNSIGNED32, "rw", obj << 16 | sub << 8 | bits)
    count = Entry(0, "Number of mapped objects", UNSIGNED8, "rw", len(default))
    return ObjectSpec(index, name, RECORD, (count, *slots))


def _pdo_comm(index: int, name: str, cob_base: int, event_timer_ms: int) -> ObjectSpec:
    return _compound(index, name, RECORD, (
        Entry(1, "COB-ID", UNSIGNED32, "rw", f"$NODEID+0x{cob_base:X}"),
        Entry(2, "Transmission type", UNSIGNED8, "rw", 255),
        Entry(3, "Inhibit time", UNSIGNED16, "rw", 0),
        Entry(5, "Event timer", UNSIGNED16, "rw", event_timer_ms),
    ))


OBJECTS: tuple[ObjectSpec, ...] = (
    _var(0x1000, "Device type", UNSIGNED32, "ro", DEVICE_TYPE),
    _var(0x1001, "Error register", UNSIGNED8, "ro", 0, pdo=True),
    _compound(0x1016, "Consumer heartbeat time", ARRAY, (
        Entry(1, "Consumer heartbeat time 1", UNSIGNED32, "rw", 0),
    )),
    _var(0x1017, "Producer heartbeat time", UNSIGNED16, "rw", 0),
    _compound(0x1018, "Identity object", RECORD, (
        Entry(1, "Vendor-ID", UNSIGNED32, "ro", VENDOR_ID),
        Entry(2, "Product code", UNSIGNED32, "ro", PRODUCT_CODE),
        Entry(3, "Revision number", UNSIGNED32, "ro", REVISION),
        Entry(4, "Serial number", UNSIGNED32, "ro", 0),
    )),
    _pdo_comm(0x1400, "RPDO1 communication parameter", 0x200, 0),
    _mapping(0x1600, "RPDO1 mapping parameter", DEFAULT_RPDO1),
    _pdo_comm(0x1800, "TPDO1 communication parameter", 0x180, 100),
    _mapping(0x1A00, "TPDO1 mapping parameter", DEFAULT_TPDO1),
    _var(0x603F, "Error code", UNSIGNED16, "ro", 0, pdo=True),
    _var(0x6040, "Controlword", UNSIGNED16, "rw", 0, pdo=True),
    _var(0x6041, "Statusword", UNSIGNED16, "ro", 0, pdo=True),
    _var(0x6060, "Modes of operation", INTEGER8, "rw", 0, pdo=True),
    _var(0x6061, "Modes of operation display", INTEGER8, "ro", 0, pdo=True),
    _var(0x6064, "Position actual value", INTEGER32, "ro", 0, pdo=True),
    _var(0x6065, "Following error window", UNSIGNED32, "rw", 2000),
    _var(0x607A, "Target position", INTEGER32, "rw", 0, pdo=True),
    _compound(0x607D, "Software position limit", ARRAY, (
        Entry(1, "Min position limit", INTEGER32, "rw", INT32_MIN),
        Entry(2, "Max position limit", INTEGER32, "rw", INT32_MAX),
    )),
    _var(0x6081, "Profile velocity", UNSIGNED32, "rw", 10000, pdo=True),
    _var(0x6083, "Profile acceleration", UNSIGNED32, "rw", 50000, pdo=True),
    _var(0x6084, "Profile deceleration", UNSIGNED32, "rw", 50000, pdo=True),
    _var(0x6502, "Supported drive modes", UNSIGNED32, "ro", SUPPORTED_MODES_PP_ONLY),
)

MANDATORY = (0x1000, 0x1001, 0x1018)


def spec(index: int) -> ObjectSpec:
    for obj in OBJECTS:
        if obj.index == index:
            return obj
    raise KeyError(f"0x{index:04X} is not in the emulated drive's object dictionary")


def _format_default(value: int | str) -> str:
    if isinstance(value, str):
        return value
    return f"0x{value:X}" if value >= 0 else str(value)


def _entry_lines(section: str, entry: Entry) -> list[str]:
    return [
        f"[{section}]",
        f"ParameterName={entry.name}",
        f"ObjectType=0x{VAR:X}",
        f"DataType=0x{entry.data_type:04X}",
        f"AccessType={entry.access}",
        f"DefaultValue={_format_default(entry.default)}",
        f"PDOMapping={int(entry.pdo_mappable)}",
        "",
    ]


def _object_lines(obj: ObjectSpec) -> list[str]:
    section = f"{obj.index:04X}"
    if obj.object_type == VAR:
        return _entry_lines(section, obj.entries[0])
    lines = [
        f"[{section}]",
        f"ParameterName={obj.name}",
        f"ObjectType=0x{obj.object_type:X}",
        f"SubNumber={len(obj.entries)}",
        "",
    ]
    for entry in obj.entries:
        lines += _entry_lines(f"{section}sub{entry.subindex:X}", entry)
    return lines


def _list_section(name: str, indices: list[int]) -> list[str]:
    lines = [f"[{name}]", f"SupportedObjects={len(indices)}"]
    lines += [f"{n}=0x{index:04X}" for n, index in enumerate(indices, start=1)]
    return lines + [""]


def eds_text() -> str:
    """The EDS (CiA 306) of the emulated drive."""
    lines = [
        "[FileInfo]",
        "FileName=pointing_cia402_drive.eds",
        "FileVersion=1",
        "FileRevision=0",
        "EDSVersion=4.0",
        "Description=Emulated CiA 402 servo drive of the pointing stack",
        "CreatedBy=firmware_iface.cia402.od",
        "",
        "[DeviceInfo]",
        "VendorName=pointing-stack (emulated)",
        f"VendorNumber=0x{VENDOR_ID:X}",
        "ProductName=Emulated CiA 402 drive",
        f"ProductNumber=0x{PRODUCT_CODE:X}",
        f"RevisionNumber=0x{REVISION:X}",
        *(f"BaudRate_{rate}=1" for rate in (125, 250, 500, 1000)),
        "SimpleBootUpMaster=0",
        "SimpleBootUpSlave=1",
        "Granularity=8",
        "DynamicChannelsSupported=0",
        "GroupMessaging=0",
        "NrOfRXPDO=1",
        "NrOfTXPDO=1",
        "LSS_Supported=0",
        "",
        "[DummyUsage]",
        *(f"Dummy{n:04d}=0" for n in range(1, 8)),
        "",
    ]
    indices = [obj.index for obj in OBJECTS]
    lines += _list_section("MandatoryObjects", [i for i in indices if i in MANDATORY])
    lines += _list_section("OptionalObjects", [i for i in indices if i not in MANDATORY])
    lines += _list_section("ManufacturerObjects", [])
    for obj in OBJECTS:
        lines += _object_lines(obj)
    return "\n".join(lines)


def write_eds(path: str | Path) -> Path:
    """Write the EDS where a client (ours or a CANopen tool) can load it."""
    path = Path(path)
    path.write_text(eds_text(), encoding="ascii")
    return path


class _EdsText(io.StringIO):
    # canopen picks the parser from the file name's suffix, so the in-memory file needs one.
    name = "pointing_cia402_drive.eds"


def object_dictionary(node_id: int) -> canopen.ObjectDictionary:
    """The dictionary parsed by canopen itself, with ``$NODEID`` resolved for ``node_id``."""
    return canopen.import_od(_EdsText(eds_text()), node_id)


def sdo_variable(sdo: SdoBase, index: int, subindex: int = 0) -> canopen.sdo.SdoVariable:
    """The SDO accessor of one variable, whether the object is a plain variable or compound."""
    obj = sdo[index]
    if isinstance(obj, (canopen.sdo.SdoRecord, canopen.sdo.SdoArray)):
        return obj[subindex]
    return obj
