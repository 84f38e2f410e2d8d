"""A model of one EtherCAT slave controller: register space, SII EEPROM, port links.

The same model serves the in-process virtual bus and (later) the network emulator, so
everything a master learns comes from reading registers, never from Python attributes.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from . import registers as R


@dataclass(frozen=True)
class SiiIdentity:
    vendor_id: int
    product_code: int
    revision: int
    serial: int
    name: str = ""
    alias: int = 0


def _crc8(data: bytes) -> int:
    """Checksum of SII words 0-6: CRC-8, polynomial 0x07, initial value 0xFF."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def _category(kind: int, payload: bytes) -> bytes:
    if len(payload) % 2:
        payload += b"\0"
    return struct.pack("<HH", kind, len(payload) // 2) + payload


def sii_image(identity: SiiIdentity) -> bytes:
    """EEPROM content: info words 0x00-0x3F, then a strings and a general category."""
    words = [0] * R.SII_FIRST_CATEGORY
    words[R.SII_ALIAS] = identity.alias
    words[R.SII_CHECKSUM] = _crc8(struct.pack("<7H", *words[:7]))
    for addr, value in (
        (R.SII_VENDOR_ID, identity.vendor_id),
        (R.SII_PRODUCT_CODE, identity.product_code),
        (R.SII_REVISION, identity.revision),
        (R.SII_SERIAL, identity.serial),
    ):
        words[addr], words[addr + 1] = value & 0xFFFF, value >> 16
    words[R.SII_SIZE] = 0x0001  # (1 + 1) KiBit
    words[R.SII_VERSION] = 0x0001
    name = identity.name.encode("ascii")[:255]
    strings = bytes([1, len(name)]) + name
    general = bytes([0, 0, 0, 1]) + bytes(12)  # group, image, order, name string indices; rest zero
    return (
        struct.pack(f"<{len(words)}H", *words)
        + _category(R.CAT_STRINGS, strings)
        + _category(R.CAT_GENERAL, general)
        + struct.pack("<H", R.CAT_END)
    )


class Esc:
    """One ESC. `links[p]` is the ESC whose port 0 is plugged into port p, if any."""

    def __init__(self, implemented: tuple[int, ...], identity: SiiIdentity, label: str = "") -> None:
        self.implemented = tuple(sorted(implemented))
        self.identity = identity
        self.label = label
        self.links: dict[int, Esc] = {}
        self.upstream: tuple[Esc, int] | None = None
        self.sii = sii_image(identity)
        self.mem = bytearray(R.REGISTER_SPACE)
        descriptor = sum(0b11 << (2 * p) for p in self.implemented)
        self.mem[R.TYPE : R.PORT_DESCRIPTOR + 1] = bytes([0x11, 0x01, 0, 0, 8, 8, 8, descriptor])
        struct.pack_into("<H", self.mem, R.FEATURES, 0x01FC)
        struct.pack_into("<H", self.mem, R.STATION_ALIAS, identity.alias)
        struct.pack_into("<H", self.mem, R.AL_STATUS, R.AL_INIT)

    # wiring -------------------------------------------------------------
    def plug(self, port: int, child: "Esc") -> None:
        if port not in self.implemented or port == 0:
            raise ValueError(f"{self.label}: port {port} is not a downstream port of this ESC")
        if port in self.links:
            raise ValueError(f"{self.label}: port {port} is already in use")
        self.links[port] = child
        child.upstream = (self, port)

    def unplug(self, port: int) -> "Esc":
        child = self.links.pop(port)
        child.upstream = None
        return child

    def exit_port(self, entry: int) -> int:
        """Where a frame that came in on `entry` leaves: closed ports loop it back inside."""
        port = R.next_port(entry)
        while port != 0 and port not in self.links:
            port = R.next_port(port)
        return port

    # register access (what a master sees) --------------------------------
    def _refresh(self) -> None:
        connected = set(self.links) | {0}
        struct.pack_into("<H", self.mem, R.DL_STATUS, R.dl_status(self.implemented, connected))

    def read(self, address: int, length: int) -> bytes:
        if address < 0 or address + length > R.REGISTER_SPACE:
            raise ValueError(f"{self.label}: register read 0x{address:04X}+{length} outside the ESC")
        if address <= R.DL_STATUS + 1 and address + length > R.DL_STATUS:
            self._refresh()
        return bytes(self.mem[address : address + length])

    def write(self, address: int, data: bytes) -> None:
        if address < 0 or address + len(data) > R.REGISTER_SPACE:
            raise ValueError(f"{self.label}: register write 0x{address:04X}+{len(data)} outside the ESC")
        read_only = {R.DL_STATUS, R.DL_STATUS + 1, R.AL_STATUS, R.AL_STATUS + 1, R.PORT_DESCRIPTOR}
        for i, byte in enumerate(data):
            if address + i not in read_only:
                self.mem[address + i] = byte
        if address <= R.EEPROM_CONTROL + 1 and address + len(data) > R.EEPROM_CONTROL:
            self._eeprom_command()
        if address <= R.AL_CONTROL and address + len(data) > R.AL_CONTROL:
            requested = self.mem[R.AL_CONTROL] & 0x0F
            if requested in (R.AL_INIT, R.AL_PREOP, R.AL_BOOT, R.AL_SAFEOP, R.AL_OP):
                struct.pack_into("<H", self.mem, R.AL_STATUS, requested)

    def _eeprom_command(self) -> None:
        control = struct.unpack_from("<H", self.mem, R.EEPROM_CONTROL)[0]
        if control & R.EEPROM_CMD_READ:
            word = struct.unpack_from("<I", self.mem, R.EEPROM_ADDRESS)[0]
            chunk = self.sii[2 * word : 2 * word + 4].ljust(4, b"\xff")
            self.mem[R.EEPROM_DATA : R.EEPROM_DATA + 4] = chunk
        struct.pack_into("<H", self.mem, R.EEPROM_CONTROL, control & ~(R.EEPROM_CMD_READ | R.EEPROM_BUSY) & 0xFFFF)

    # helpers a master would implement ------------------------------------
    def read_u16(self, address: int) -> int:
        return struct.unpack("<H", self.read(address, 2))[0]

    def read_sii_u32(self, word: int) -> int:
        """Through the EEPROM interface, as SOEM does: address, read command, data."""
        self.write(R.EEPROM_ADDRESS, struct.pack("<I", word))
        self.write(R.EEPROM_CONTROL, struct.pack("<H", R.EEPROM_CMD_READ))
        return struct.unpack("<I", self.read(R.EEPROM_DATA, 4))[0]
