"""A CANopen object dictionary (CiA 301) as a slave holds it: what its CoE SDO server reads
and writes. Plain data: (index, subindex) -> entry with a data type, an access and a value.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Callable

#: CiA 301 data types: code -> (name, struct format or None for strings)
DATA_TYPES: dict[int, tuple[str, str | None]] = {
    0x0001: ("bool", "<?"), 0x0002: ("i8", "<b"), 0x0003: ("i16", "<h"), 0x0004: ("i32", "<i"),
    0x0005: ("u8", "<B"), 0x0006: ("u16", "<H"), 0x0007: ("u32", "<I"), 0x0008: ("f32", "<f"),
    0x0009: ("str", None), 0x000A: ("bytes", None), 0x0011: ("f64", "<d"), 0x0015: ("i64", "<q"),
    0x001B: ("u64", "<Q"),
}
TYPE_CODES = {name: code for code, (name, _) in DATA_TYPES.items()}
BOOL, I8, I16, I32, U8, U16, U32, F32, STR, BYTES = (TYPE_CODES[n] for n in
                                                   ("bool", "i8", "i16", "i32", "u8", "u16", "u32", "f32", "str", "bytes"))


class ObjectError(Exception):
    """An SDO the dictionary refuses; `code` is the SDO abort code it answers with."""

    def __init__(self, code: int) -> None:
        super().__init__(f"0x{code:08X}: {ABORT_CODES.get(code, 'unknown abort code')}")
        self.code = code


#: SDO abort codes (CiA 301, ETG.1000.6), as every error that names one says them
ABORT_CODES: dict[int, str] = {
    0x05030000: "toggle bit not changed",
    0x05040000: "SDO protocol timeout",
    0x05040001: "client/server command specifier not valid or unknown",
    0x05040005: "out of memory",
    0x06010000: "unsupported access to an object",
    0x06010001: "attempt to read a write-only object",
    0x06010002: "attempt to write a read-only object",
    0x06010003: "subindex cannot be written, subindex 0 must be 0 for write access",
    0x06010004: "SDO complete access not supported for objects of variable length",
    0x06020000: "object does not exist in the object dictionary",
    0x06040041: "object cannot be mapped into the PDO",
    0x06040042: "the number and length of the objects to be mapped would exceed the PDO length",
    0x06070010: "data type does not match, length of service parameter does not match",
    0x06070012: "data type does not match, length of service parameter too high",
    0x06070013: "data type does not match, length of service parameter too low",
    0x06090011: "subindex does not exist",
    0x06090030: "value range of parameter exceeded",
    0x06090031: "value of parameter written too high",
    0x06090032: "value of parameter written too low",
    0x08000000: "general error",
    0x08000020: "data cannot be transferred or stored to the application",
    0x08000021: "data cannot be transferred or stored to the application because of local control",
    0x08000022: "data cannot be transferred or stored to the application because of the present device state",
    0x08000023: "object dictionary dynamic generation fails or no object dictionary is present",
}

#: emergency error codes (CiA 301), by their most specific prefix: what the slave complains of
EMERGENCY_CODES: dict[int, str] = {
    0x0000: "error reset or no error", 0x1000: "generic error", 0x2000: "current", 0x2100: "current, device input side",
    0x2200: "current inside the device", 0x2300: "current, device output side", 0x3000: "voltage",
    0x3100: "mains voltage", 0x3200: "voltage inside the device", 0x3300: "output voltage", 0x4000: "temperature",
    0x4100: "ambient temperature", 0x4200: "device temperature", 0x5000: "device hardware", 0x6000: "device software",
    0x6100: "internal software", 0x6200: "user software", 0x6300: "data set", 0x7000: "additional modules",
    0x8000: "monitoring", 0x8100: "communication", 0x8110: "CAN overrun", 0x8130: "life guard or heartbeat error",
    0x8200: "protocol error", 0x8210: "PDO not processed due to length error", 0x9000: "external error",
    0xF000: "additional functions", 0xFF00: "device specific",
}
#: the error register's bits (0x1001, CiA 301)
ERROR_REGISTER_BITS = ("generic", "current", "voltage", "temperature", "communication", "device profile specific",
                       "reserved", "manufacturer specific")


def error_meaning(code: int) -> str:
    """What a CiA 301 / 402 error code (an emergency's, a drive's 0x603F) means, by its most specific prefix."""
    return next((EMERGENCY_CODES[k] for k in (code, code & 0xFF00, code & 0xF000) if k in EMERGENCY_CODES), "unknown")


def emergency_text(code: int, register: int) -> str:
    """An emergency's error code and error register, each with what it means."""
    meaning = error_meaning(code)
    bits = [name for k, name in enumerate(ERROR_REGISTER_BITS) if register >> k & 1]
    return f"error code 0x{code:04X} ({meaning}), error register 0x{register:02X} ({', '.join(bits) or 'none'})"


NO_OBJECT, NO_SUBINDEX, READ_ONLY, TYPE_MISMATCH = 0x06020000, 0x06090011, 0x06010002, 0x06070010
TOO_LONG, TOO_SHORT = 0x06070012, 0x06070013
UNSUPPORTED_ACCESS = 0x06010000  # e.g. a complete access to a slave without it


@dataclass
class Entry:
    """One subindex: its data type (CiA 301 code), access (ro, rw, wo) and value (encoded)."""

    dtype: int
    access: str
    data: bytes
    max_length: int = 0  # strings and octet strings: the most bytes a download may write

    def fits(self, data: bytes) -> None:
        """Refuse a download that does not fit the entry's type (the abort code says how)."""
        fmt = DATA_TYPES[self.dtype][1]
        if fmt is None:
            if len(data) > self.max_length:
                raise ObjectError(TOO_LONG)
            return
        size = struct.calcsize(fmt)
        if len(data) != size:
            raise ObjectError(TOO_LONG if len(data) > size else TOO_SHORT)


def encode(dtype: int, value) -> bytes:
    """A value as the dictionary stores it (little-endian; strings in ASCII)."""
    fmt = DATA_TYPES[dtype][1]
    if fmt is None:
        return value.encode("ascii") if isinstance(value, str) else bytes(value)
    return struct.pack(fmt, value)


def decode(dtype: int, data: bytes):
    """What `encode` wrote."""
    fmt = DATA_TYPES[dtype][1]
    if fmt is None:
        return data.rstrip(b"\0").decode("ascii", "replace") if dtype == STR else data
    return struct.unpack(fmt, data[: struct.calcsize(fmt)])[0]


class ObjectDictionary:
    """A slave's objects: read and written by its SDO server, one subindex at a time."""

    def __init__(self) -> None:
        self.entries: dict[tuple[int, int], Entry] = {}
        #: the slave application's own rules for a download (a drive's mapping only in PRE-OP, …):
        #: called with (index, subindex, data) before the value is stored; raises ObjectError
        self.guard: Callable[[int, int, bytes], None] | None = None

    def add(self, index: int, sub: int, dtype: int, value, access: str = "ro", max_length: int = 0) -> None:
        """An entry (a record's subindex 0 is its count, added with it)."""
        data = encode(dtype, value)
        self.entries[(index, sub)] = Entry(dtype, access, data, max(max_length, len(data)))

    def record(self, index: int, dtype: int, values, access: str = "ro") -> None:
        """A record or array: subindex 0 holds the number of entries (u8), then one per value."""
        self.add(index, 0, U8, len(values))
        for k, v in enumerate(values, start=1):
            self.add(index, k, dtype, v, access)

    def _entry(self, index: int, sub: int) -> Entry:
        entry = self.entries.get((index, sub))
        if entry is None:
            raise ObjectError(NO_SUBINDEX if any(i == index for i, _ in self.entries) else NO_OBJECT)
        return entry

    def read(self, index: int, sub: int) -> bytes:
        """An upload: the entry's bytes."""
        entry = self._entry(index, sub)
        if entry.access == "wo":
            raise ObjectError(0x06010001)
        return entry.data

    def writable(self, index: int, sub: int) -> Entry:
        """The entry a download may write; refused (with its abort code) when there is none."""
        entry = self._entry(index, sub)
        if entry.access == "ro":
            raise ObjectError(READ_ONLY)
        return entry

    def write(self, index: int, sub: int, data: bytes) -> None:
        """A download: checked against the entry's access and type, then stored."""
        entry = self.writable(index, sub)
        entry.fits(data)
        if self.guard is not None:
            self.guard(index, sub, data)
        entry.data = bytes(data)

    def value(self, index: int, sub: int):
        """An entry's decoded value (for the slave's own application)."""
        entry = self._entry(index, sub)
        return decode(entry.dtype, entry.data)


#: CiA 301 identity object; its subindex 4 is the serial (a commercial drive's SII often says 0)
IDENTITY, IDENTITY_SERIAL = 0x1018, 4
#: CiA 301 device type 0x1000 of a module without a device profile
NO_PROFILE = 0x00000000
#: manufacturer-specific area: a unit's notes, free text a lab may keep on the module itself
UNIT_NOTES, UNIT_NOTES_MAX = 0x2000, 512


def module_objects(vendor_id: int, product_code: int, revision: int, serial: int, name: str,
                   software: str = "plugwork emulated ESC") -> ObjectDictionary:
    """The communication objects (CiA 301) every CoE module answers: device type, name,
    versions, identity, its sync managers' communication types, and a manufacturer-specific
    text the unit keeps (long enough for a segmented transfer)."""
    od = ObjectDictionary()
    od.add(0x1000, 0, U32, NO_PROFILE)
    od.add(0x1001, 0, U8, 0)  # error register
    od.add(0x1008, 0, STR, name)
    od.add(0x1009, 0, STR, f"rev {revision}")
    od.add(0x100A, 0, STR, software)
    od.record(IDENTITY, U32, [vendor_id, product_code, revision, serial])
    od.record(0x1C00, U8, [1, 2])  # SM0 mailbox receive, SM1 mailbox send; no process data
    od.add(UNIT_NOTES, 0, STR, "", access="rw", max_length=UNIT_NOTES_MAX)
    return od
