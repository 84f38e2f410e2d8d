"""The CiA 402 drive profile (IEC 61800-7-201, ETG.6010) as the standard writes it: the
objects, the state machine as the statusword shows it and the controlword's commands, the
process data mapping (CiA 301) and the scaling between a drive's units and SI.

Both sides read it here: the master's use of a drive (`bus.master.drive`) and the emulated
drive (`bus.slave.cia402_device`), neither from the other. Pure functions and plain data.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Callable


# objects (CiA 402)
ERROR_CODE, CONTROLWORD, STATUSWORD = 0x603F, 0x6040, 0x6041
QUICK_STOP_OPTION, HALT_OPTION = 0x605A, 0x605D
MODES, MODES_DISPLAY = 0x6060, 0x6061
POSITION, VELOCITY, TARGET_TORQUE, RATED_TORQUE, TORQUE = 0x6064, 0x606C, 0x6071, 0x6076, 0x6077
TARGET_POSITION, ENCODER_RESOLUTION, GEAR_RATIO, SUPPORTED_MODES = 0x607A, 0x608F, 0x6091, 0x6502
MAX_TORQUE, CURRENT, TORQUE_OFFSET, DIGITAL_INPUTS = 0x6072, 0x6078, 0x60B2, 0x60FD
DEVICE_TYPE, RX_ASSIGN, TX_ASSIGN, RX_PDO, TX_PDO = 0x1000, 0x1C12, 0x1C13, 0x1600, 0x1A00
PROFILE = 402  # 0x1000 low word of a CiA 402 device

#: modes of operation (0x6060)
CSP, CSV, CST = 8, 9, 10
MODE_NAMES = {0: "none", 1: "profile position", 3: "profile velocity", 4: "profile torque", 6: "homing",
              CSP: "cyclic synchronous position", CSV: "cyclic synchronous velocity", CST: "cyclic synchronous torque"}

# controlword commands (bits 0-3, 7) and the halt bit
DISABLE_VOLTAGE, QUICK_STOP, SHUTDOWN, SWITCH_ON, ENABLE_OPERATION = 0x0000, 0x0002, 0x0006, 0x0007, 0x000F
FAULT_RESET, HALT = 0x0080, 0x0100

# states, as the statusword shows them: (mask, value, name)
NOT_READY, SWITCH_ON_DISABLED, READY, SWITCHED_ON = "not ready to switch on", "switch on disabled", "ready to switch on", "switched on"
ENABLED, QUICK_STOP_ACTIVE, FAULT_REACTION, FAULT = "operation enabled", "quick stop active", "fault reaction active", "fault"
STATES = ((0x4F, 0x00, NOT_READY), (0x4F, 0x40, SWITCH_ON_DISABLED), (0x6F, 0x21, READY), (0x6F, 0x23, SWITCHED_ON),
          (0x6F, 0x27, ENABLED), (0x6F, 0x07, QUICK_STOP_ACTIVE), (0x4F, 0x0F, FAULT_REACTION), (0x4F, 0x08, FAULT))
STATUSWORD_BITS = {SWITCH_ON_DISABLED: 0x0040, READY: 0x0021, SWITCHED_ON: 0x0023, ENABLED: 0x0027,
                   QUICK_STOP_ACTIVE: 0x0007, FAULT_REACTION: 0x000F, FAULT: 0x0008, NOT_READY: 0x0000}
VOLTAGE_ENABLED, WARNING, REMOTE, TARGET_REACHED, FOLLOWS_COMMAND = 0x0010, 0x0080, 0x0200, 0x0400, 0x1000


def state_of(statusword: int) -> str:
    """The drive's state by name, from its statusword."""
    return next((name for mask, value, name in STATES if statusword & mask == value), f"unknown (0x{statusword:04X})")


# the process data of a torque-controlled joint: (index, subindex, bits)
Entry = tuple[int, int, int]
OBJECT_NAMES = {CONTROLWORD: "controlword", STATUSWORD: "statusword", MODES: "modes of operation",
                MODES_DISPLAY: "modes of operation display", TARGET_TORQUE: "target torque",
                TARGET_POSITION: "target position", POSITION: "position actual value",
                VELOCITY: "velocity actual value", TORQUE: "torque actual value", ERROR_CODE: "error code",
                RATED_TORQUE: "motor rated torque", ENCODER_RESOLUTION: "position encoder resolution",
                GEAR_RATIO: "gear ratio", MAX_TORQUE: "max torque", CURRENT: "current actual value",
                TORQUE_OFFSET: "torque offset", DIGITAL_INPUTS: "digital inputs"}
_FORMATS = {8: "b", 16: "h", 32: "i"}
# the objects of an unsigned type; the others (a manufacturer's too) are read and written as signed
UNSIGNED = {CONTROLWORD, STATUSWORD, ERROR_CODE, MAX_TORQUE, DIGITAL_INPUTS}


def entry_type(index: int, bits: int) -> str:
    """A mapped entry's data type by short name ('u16', 'i32'; 'padding' for index 0)."""
    if index == 0:
        return "padding"
    return ("u" if index in UNSIGNED else "i") + str(bits)


def object_name(index: int, sub: int = 0) -> str:
    """'0x6071:00 (target torque)'."""
    name = OBJECT_NAMES.get(index)
    return f"0x{index:04X}:{sub:02X}" + (f" ({name})" if name else "")


@dataclass(frozen=True)
class Layout:
    """Where each mapped object sits in a drive's outputs or inputs (byte offsets)."""

    entries: tuple[Entry, ...]

    def __post_init__(self) -> None:
        fields, bit = {}, 0
        for index, _, bits in self.entries:
            if index and bits in _FORMATS and bit % 8 == 0:  # index 0: padding
                fields[index] = (bit // 8, struct.Struct("<" + (_FORMATS[bits].upper() if index in UNSIGNED else _FORMATS[bits])))
            bit += bits
        object.__setattr__(self, "_fields", fields)
        object.__setattr__(self, "size", (bit + 7) // 8)  # bytes of the process image, padding included

    def missing(self, needed: tuple[Entry, ...]) -> list[Entry]:
        """The needed objects this layout does not hold (with the size they need)."""
        have = {(i, s): b for i, s, b in self.entries}
        return [e for e in needed if have.get(e[:2]) != e[2]]

    def pack(self, values: dict[int, int], into: bytearray) -> None:
        """The mapped ones of `values` (object index -> value) into a process image."""
        for index, value in values.items():
            field = self._fields.get(index)
            if field is not None:
                field[1].pack_into(into, field[0], value)

    def unpack(self, data: bytes) -> dict[int, int]:
        """Every mapped object's value (object index -> value) from a process image."""
        return {index: fmt.unpack_from(data, at)[0] for index, (at, fmt) in self._fields.items()}


def entry_word(entry: Entry) -> int:
    """A mapping entry as 0x16xx/0x1Axx hold it: index << 16 | subindex << 8 | bits."""
    index, sub, bits = entry
    return index << 16 | sub << 8 | bits


def entry_of(word: int) -> Entry:
    """What `entry_word` wrote: (index, subindex, bits)."""
    return word >> 16, (word >> 8) & 0xFF, word & 0xFF


@dataclass(frozen=True)
class Scaling:
    """A drive's units: encoder increments per motor revolution (0x608F), motor revolutions
    per output revolution (0x6091), and the motor's rated torque in N m (0x6076, mN m)."""

    counts_per_revolution: int
    gear_ratio: float
    rated_torque: float

    @classmethod
    def of_joint(cls, joint) -> "Scaling":
        """The units a joint module's catalog entry gives its CiA 402 drive (`joint.drive.cia402`)."""
        c = joint.drive.cia402
        return cls(c.counts_per_revolution, joint.gear_ratio, c.rated_torque)

    def position(self, counts: int) -> float:
        """rad at the output."""
        return counts * 2 * math.pi / (self.counts_per_revolution * self.gear_ratio)

    def counts(self, rad: float) -> int:
        """Encoder increments of an output angle."""
        return round(float(rad) * self.counts_per_revolution * self.gear_ratio / (2 * math.pi))  # float(): NumPy's round is slow

    def torque(self, permille: int) -> float:
        """N m at the output: thousandths of the rated motor torque, times the transmission."""
        return permille * self.rated_torque * self.gear_ratio / 1000

    def permille(self, newton_metres: float) -> int:
        """An output torque in thousandths of the rated motor torque (INT16, saturated)."""
        value = round(float(newton_metres) * 1000 / (self.rated_torque * self.gear_ratio))
        return max(-32768, min(32767, value))

    def disagreements(self, other: "Scaling") -> list[str]:
        """How `other` (a description's) differs from this one (the drive's)."""
        out = []
        if self.counts_per_revolution != other.counts_per_revolution:
            out.append(f"encoder increments per revolution (0x608F): drive {self.counts_per_revolution}, "
                       f"description {other.counts_per_revolution}")
        if not math.isclose(self.gear_ratio, other.gear_ratio, rel_tol=1e-6):
            out.append(f"gear ratio (0x6091): drive {self.gear_ratio:g}, description {other.gear_ratio:g}")
        if abs(self.rated_torque - other.rated_torque) > 5e-4:
            out.append(f"rated torque (0x6076): drive {self.rated_torque:g} N m, description {other.rated_torque:g} N m")
        return out


Read = Callable[[int, int], bytes]
Write = Callable[[int, int, bytes], None]


def unsigned(data: bytes, size: int) -> int:
    """A little-endian unsigned value of `size` bytes (a short answer padded with zeros)."""
    return int.from_bytes(data[:size].ljust(size, b"\0"), "little")


def assigned_pdos(read: Read, assign: int) -> list[tuple[int, tuple[Entry, ...]]]:
    """The PDOs assigned to a sync manager (0x1C12 / 0x1C13), each with its entries."""
    out = []
    for k in range(1, unsigned(read(assign, 0), 1) + 1):
        pdo = unsigned(read(assign, k), 2)
        out.append((pdo, tuple(entry_of(unsigned(read(pdo, j), 4)) for j in range(1, unsigned(read(pdo, 0), 1) + 1))))
    return out


def read_mapping(read: Read, assign: int) -> Layout:
    """The mapping in force: the entries of the PDOs assigned, in order."""
    return Layout(tuple(e for _, entries in assigned_pdos(read, assign) for e in entries))
