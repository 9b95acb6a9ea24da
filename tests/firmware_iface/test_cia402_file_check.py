"""A vendor file's fields checked on its own text, where canopen's reader lets them through:
each refusal names the file, the section and the field; what a vendor file legitimately
writes (hex bit patterns of signed objects) is read as the drive reads it."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from firmware_iface.cia402 import od
from firmware_iface.cia402.errors import Cia402DictionaryError

POSITION = ("[6064]\nParameterName=Position actual value\nObjectType=0x7\nDataType=0x0004\nAccessType=ro\n"
            "DefaultValue=0x0")
MODE = "[6060]\nParameterName=Modes of operation\nObjectType=0x7\nDataType=0x0002\n"


def _file(tmp_path, old: str, new: str):
    text = od.eds_text()
    assert old in text
    path = tmp_path / "vendor.eds"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(("new", "said"), [
    (POSITION.replace("DataType=0x0004", "DataType=0x0099"), "[6064] DataType = 0x0099: not a CiA 301 data type"),
    (POSITION.replace("DefaultValue=0x0", "DefaultValue=abc"), "[6064] DefaultValue = abc: not a number"),
    (POSITION.replace("DataType=0x0004", "DataType=0x0009"),
     "[6064] DataType = VISIBLE_STRING: CiA 402 and 301 define 0x6064 as an integer"),
    (POSITION + "\nLowLimit=100\nHighLimit=-100", "[6064] LowLimit 100 is above HighLimit -100 (INTEGER32)"),
    (POSITION.replace("DefaultValue=0x0", "DefaultValue=5") + "\nLowLimit=10\nHighLimit=20",
     "[6064] DefaultValue = 5: outside [10, 20]"),
    (POSITION.replace("DefaultValue=0x0", "DefaultValue=0x1FFFFFFFF"), "[6064] DefaultValue = 0x1FFFFFFFF: outside"),
])
def test_a_field_canopen_would_let_through_is_refused_naming_file_section_and_field(tmp_path, new, said):
    path = _file(tmp_path, POSITION, new)
    with pytest.raises(Cia402DictionaryError) as refused:
        od.load(path, 1)
    assert re.search(rf"{re.escape(str(path))}:\d+: {re.escape(said)}", str(refused.value)), refused.value


def test_a_signed_default_written_in_hex_is_its_twos_complement(tmp_path):
    path = _file(tmp_path, POSITION, POSITION.replace("DefaultValue=0x0", "DefaultValue=0x88CA6C00"))
    assert od.load(path, 1)[0x6064].default == -2_000_000_000


def test_hex_limits_spanning_every_bit_pattern_of_a_signed_object_are_its_whole_range(tmp_path):
    # as Faulhaber's files write 0x6061 (INTEGER8): LowLimit=0x00, HighLimit=0xFF
    path = _file(tmp_path, MODE, MODE + "LowLimit=0x00\nHighLimit=0xFF\n")
    od.load(path, 1)


def test_the_emulator_refuses_such_a_file_in_one_line(tmp_path):
    path = _file(tmp_path, POSITION, POSITION.replace("DefaultValue=0x0", "DefaultValue=abc"))
    done = subprocess.run([sys.executable, "-m", "pointing.cli", "emulate", "cia402", "--interface", "virtual",
                           "--channel", "x", "--eds", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    said = r"\[6064\] DefaultValue = abc: not a number"
    assert re.search(rf"argument --eds: {re.escape(str(path))}:\d+: {said}", last), last
