"""The bus snapshot format and the ESC registers the virtual bus serves."""

import json

import pytest

from plugwork.bus import build_virtual_bus, load_snapshot, parse_snapshot
from plugwork.bus.standard import registers as R
from plugwork.bus.slave.esc import Esc, SiiIdentity, _crc8
from plugwork.errors import SnapshotError
from plugwork.examples import load_example

from conftest import snapshot_of


def test_json_round_trip(tmp_path, catalog):
    snap = snapshot_of("two_arms", catalog)
    path = tmp_path / "s.json"
    path.write_text(snap.to_json())
    assert load_snapshot(path) == snap
    first = json.loads(path.read_text())["slaves"][0]
    assert list(first) == ["position", "dl_status", "port_descriptor", "vendor_id", "product_code", "revision", "serial"]


def test_open_ports_instead_of_dl_status():
    s = parse_snapshot({"slaves": [{"position": 1, "open_ports": [3, 0], "port_descriptor": 255,
                                    "vendor_id": 1, "product_code": 2, "revision": 3, "serial": 4}]})
    assert s.slaves[0].ports_open == (0, 3)


def test_issue_example_dl_status_word():
    # 23057 = 0x5A11: ports 0 and 1 have loop open + communication, ports 2 and 3 are closed
    assert R.open_ports(23057) == (0, 1)


@pytest.mark.parametrize(
    "slave, words",
    [
        ({"position": 1, "port_descriptor": 255, "vendor_id": 1, "product_code": 2, "revision": 3, "serial": 4},
         "exactly one of dl_status and open_ports"),
        ({"position": 1, "dl_status": 1, "vendor_id": 1, "product_code": 2, "revision": 3, "serial": 4},
         "position 1), field port_descriptor: Field required"),
        ({"position": 1, "dl_status": 70000, "port_descriptor": 255, "vendor_id": 1, "product_code": 2,
          "revision": 3, "serial": 4}, "field dl_status"),
        ({"position": 2, "dl_status": 1, "port_descriptor": 255, "vendor_id": 1, "product_code": 2,
          "revision": 3, "serial": 4}, "slave 1: its position field says 2"),
    ],
)
def test_malformed_snapshot_is_a_clear_error(slave, words):
    with pytest.raises(SnapshotError, match=words.replace("(", r"\(").replace(")", r"\)")):
        parse_snapshot({"slaves": [slave]}, "bus.json")


def test_unreadable_and_non_json(tmp_path):
    with pytest.raises(SnapshotError, match="cannot read"):
        load_snapshot(tmp_path / "missing.json")
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(SnapshotError, match="x.json: not valid JSON"):
        load_snapshot(tmp_path / "x.json")


def test_dl_status_bits_follow_the_ports():
    esc = Esc((0, 1, 2, 3), SiiIdentity(1, 2, 3, 4))
    child = Esc((0, 1), SiiIdentity(1, 2, 3, 5))
    esc.plug(2, child)
    dl = esc.read_u16(R.DL_STATUS)
    assert dl & (1 << 4) and dl & (1 << 6)  # physical link on ports 0 and 2
    assert not dl & (1 << 8) and dl & (1 << 9)  # port 0: loop open, communication
    assert dl & (1 << 10) and not dl & (1 << 11)  # port 1: loop closed, no communication
    assert R.open_ports(dl) == (0, 2)
    assert esc.read(R.PORT_DESCRIPTOR, 1)[0] == 0xFF and child.read(R.PORT_DESCRIPTOR, 1)[0] == 0x0F


def test_sii_through_the_eeprom_interface():
    esc = Esc((0, 1), SiiIdentity(0x00504C57, 0x01020301, 7, 123456789, name="joint"))
    assert esc.read_sii_u32(R.SII_VENDOR_ID) == 0x00504C57
    assert esc.read_sii_u32(R.SII_PRODUCT_CODE) == 0x01020301
    assert esc.read_sii_u32(R.SII_REVISION) == 7
    assert esc.read_sii_u32(R.SII_SERIAL) == 123456789
    assert esc.sii[2 * R.SII_CHECKSUM] == _crc8(esc.sii[:14])
    # first category is the strings category holding the name
    cat, words = esc.read_sii_u32(R.SII_FIRST_CATEGORY) & 0xFFFF, esc.read_sii_u32(R.SII_FIRST_CATEGORY) >> 16
    assert cat == R.CAT_STRINGS and words >= 3


def _crc8_by_division(data: bytes) -> int:
    """CRC as the remainder of M(x)·x^8 mod x^8+x^2+x+1, with the 0xFF preset folded into M."""
    msg = bytearray(data)
    msg[0] ^= 0xFF
    value = int.from_bytes(bytes(msg), "big") << 8
    poly = 0x107
    for shift in range(value.bit_length() - 9, -1, -1):
        if value >> (shift + 8) & 1:
            value ^= poly << shift
    return value


@pytest.mark.parametrize("data", [bytes(14), b"123456789", bytes(range(14)), b"\x0c\x80\x6e\x00" + bytes(10)])
def test_sii_checksum_is_crc8_poly07_preset_ff(data):
    assert _crc8(data) == _crc8_by_division(data)


def test_ring_order_is_the_frame_walk_not_the_file_order(catalog):
    # in the file, branch_1 is listed first; on the ring, ESC 0's port 3 (ESC 1 of the base) comes first
    bus = build_virtual_bus(load_example("two_arms"), catalog)
    labels = [esc.label for esc in bus.ring()]
    assert labels[:3] == ["base/esc0", "base/esc1", "a_yaw/esc0"]
