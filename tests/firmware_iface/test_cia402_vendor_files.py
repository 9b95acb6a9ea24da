"""Real vendors' EDS/DCF files (tests/firmware_iface/data/vendor_eds, PROVENANCE.md says whose):
each is read, checked and planned for; the quirks canopen refuses are read leniently, and what
cannot be read is refused naming the file and the line."""

from __future__ import annotations

import configparser
import re
from pathlib import Path

import canopen
import pytest

from firmware_iface.cia402 import Cia402DictionaryError, od
from firmware_iface.cia402.negotiation import plan

CORPUS = Path(__file__).parent / "data" / "vendor_eds"
FILES = sorted(p for p in CORPUS.iterdir() if p.suffix.lower() in (".eds", ".dcf"))


def test_the_corpus_is_eight_vendors_each_file_with_its_provenance():
    provenance = (CORPUS / "PROVENANCE.md").read_text()
    rows = [line.split("|") for line in provenance.splitlines()
            if line.startswith("| ") and line.split("|")[1].strip().endswith((".eds", ".dcf"))]
    listed = {cells[1].strip(): cells for cells in rows}
    assert set(listed) == {p.name for p in FILES}
    for cells in listed.values():  # repository, path and a 40-digit commit for every file
        assert cells[4].strip().startswith("https://github.com/") and re.fullmatch(r"[0-9a-f]{40}", cells[6].strip())
    vendors = {cells[2].split("(")[0].split()[0].upper() for cells in listed.values()}
    assert len(vendors) >= 8, vendors


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_every_vendor_file_is_read_and_planned_for(path):
    dictionary, _ = od.load_with_notes(path, 5)
    drive = plan(5, dictionary)
    assert drive.pdo in ("remap", "fixed", "sdo") and drive.supervision in ("heartbeat", "guarding", "none")
    assert od.find_variable(dictionary, 0x6041) is not None


def _quirky(text: str) -> str:
    """The quirks of real files canopen refuses, all at once: lower-case object sections and
    keys, ``[comments]`` with ``lines=0``, upper-case access types, a decimal number with
    leading zeros, inline comments."""
    text = re.sub(r"^\[([0-9A-F]{4})(sub[0-9A-F]+)?\]", lambda m: m.group(0).lower(), text, flags=re.M)
    text = re.sub(r"^DataType=", "datatype=", text, flags=re.M)
    text = re.sub(r"^AccessType=(\w+)", lambda m: "ACCESSTYPE=" + m.group(1).upper(), text, flags=re.M)
    text = re.sub(r"^(PDOMapping=\d)\s*$", r"\1 ; as shipped", text, flags=re.M)
    text = re.sub(r"^SubNumber=(\d+)\s*$", lambda m: f"SubNumber=00{m.group(1)}", text, flags=re.M)
    return re.sub(r"^\[Comments\]\nLines=\d+\n(Line\d+=.*\n)*", "[comments]\nlines=0\n", text, flags=re.M)


def _shape(dictionary) -> dict:
    out = {}
    for index, obj in dictionary.indices.items():
        for var in [obj] if isinstance(obj, canopen.objectdictionary.ODVariable) else obj.subindices.values():
            out[(index, var.subindex)] = (var.data_type, var.access_type, var.default, var.min, var.max,
                                          var.pdo_mappable)
    return out


def test_the_quirks_canopen_refuses_are_read_to_the_same_dictionary(tmp_path):
    original = CORPUS / "maxon_epos2_347717.eds"
    text = original.read_text(encoding="latin-1").replace("\r\n", "\n")
    quirky = tmp_path / "quirky.eds"
    quirky.write_text(_quirky(text))
    with pytest.raises(configparser.NoOptionError):
        canopen.objectdictionary.import_od(str(quirky), 1)  # canopen as it is: refused
    # Latin-1 text with a character UTF-8 cannot decode, as older vendor tools write.
    quirky.write_bytes(_quirky(text).replace("[FileInfo]", "[FileInfo]\n; \u00a9 maxon", 1).encode("latin-1"))
    with pytest.raises(UnicodeDecodeError):
        canopen.objectdictionary.import_od(str(quirky), 1)
    read, notes = od.load_with_notes(quirky, 1)
    assert _shape(read) == _shape(od.load(original, 1))
    said = " ".join(notes)
    assert "latin-1" in said or "cp1252" in said
    assert "inline comment" in said and "leading zeros" in said and "another case" in said


@pytest.mark.parametrize(("line", "said"), [
    ("this is no key", "neither a section, a key = value nor a comment"),
    ("[6041", "section header without its closing ']'"),
    ("DataType=0x0005", "contradicts DataType = 0x0006"),
])
def test_what_cannot_be_read_is_refused_naming_file_and_line(tmp_path, line, said):
    text = (CORPUS / "technosoft_ipos.eds").read_text(encoding="latin-1").replace("\r\n", "\n")
    lines = text.splitlines()
    at = lines.index("[6041]") + 4  # inside the statusword's section, after its DataType
    lines.insert(at, line)
    path = tmp_path / "broken.eds"
    path.write_text("\n".join(lines) + "\n", encoding="latin-1")
    with pytest.raises(Cia402DictionaryError) as refused:
        od.load(path, 1)
    assert f"{path}:{at + 1}: " in str(refused.value) and said in str(refused.value), refused.value
