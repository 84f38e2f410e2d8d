"""The CiA 402 drive profile (IEC 61800-7-201, ETG.6010) as a master uses it: the objects,
the state machine read from the statusword and walked with the controlword, the process
data a torque-controlled joint needs, and the scaling between the drive's units and SI.

Pure functions and plain data: the SOEM backend does the I/O, the emulated drive
(`bus.cia402_device`) implements the other side from the same standard.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Callable

from .objects import UNSUPPORTED_ACCESS, ObjectError, error_meaning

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


def towards_enabled(statusword: int, last: int) -> int:
    """The controlword that takes a drive one step towards "operation enabled" (the
    standard's transitions 2, 3, 4; 15 from fault on a rising edge of bit 7; 12 out of
    quick stop). `last` is the controlword sent before, for the fault reset's edge."""
    state = state_of(statusword)
    if state == FAULT:
        return DISABLE_VOLTAGE if last & FAULT_RESET else FAULT_RESET
    return {SWITCH_ON_DISABLED: SHUTDOWN, READY: SWITCH_ON, SWITCHED_ON: ENABLE_OPERATION,
            ENABLED: ENABLE_OPERATION}.get(state, DISABLE_VOLTAGE)


# the process data of a torque-controlled joint: (index, subindex, bits)
Entry = tuple[int, int, int]
RX_NEEDED: tuple[Entry, ...] = ((CONTROLWORD, 0, 16), (MODES, 0, 8), (TARGET_TORQUE, 0, 16))
TX_NEEDED: tuple[Entry, ...] = ((STATUSWORD, 0, 16), (MODES_DISPLAY, 0, 8), (POSITION, 0, 32), (VELOCITY, 0, 32),
                                (TORQUE, 0, 16), (ERROR_CODE, 0, 16))
CSP_HOLD: Entry = (TARGET_POSITION, 0, 32)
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


class DriveSetupError(Exception):
    """A drive that cannot be set up as a torque-controlled joint (the message names the object)."""


Read = Callable[[int, int], bytes]
Write = Callable[[int, int, bytes], None]


def _u(data: bytes, size: int) -> int:
    return int.from_bytes(data[:size].ljust(size, b"\0"), "little")


def read_scaling(read: Read) -> Scaling:
    """The drive's own units (its objects 0x608F, 0x6091, 0x6076)."""
    try:
        increments, revolutions = _u(read(ENCODER_RESOLUTION, 1), 4), _u(read(ENCODER_RESOLUTION, 2), 4)
        motor, shaft = _u(read(GEAR_RATIO, 1), 4), _u(read(GEAR_RATIO, 2), 4)
        rated = _u(read(RATED_TORQUE, 0), 4)
    except ObjectError as e:
        raise DriveSetupError(f"cannot read its units: {e}") from None
    if not (increments and revolutions and motor and shaft and rated):
        raise DriveSetupError(f"its units are not set (0x608F {increments}/{revolutions}, 0x6091 {motor}/{shaft}, "
                              f"0x6076 {rated} mN m)")
    return Scaling(increments // revolutions, motor / shaft, rated / 1000)


def assigned_pdos(read: Read, assign: int) -> list[tuple[int, tuple[Entry, ...]]]:
    """The PDOs assigned to a sync manager (0x1C12 / 0x1C13), each with its entries."""
    out = []
    for k in range(1, _u(read(assign, 0), 1) + 1):
        pdo = _u(read(assign, k), 2)
        out.append((pdo, tuple(entry_of(_u(read(pdo, j), 4)) for j in range(1, _u(read(pdo, 0), 1) + 1))))
    return out


def read_mapping(read: Read, assign: int) -> Layout:
    """The mapping in force: the entries of the PDOs assigned, in order."""
    return Layout(tuple(e for _, entries in assigned_pdos(read, assign) for e in entries))


def write_mapping(write: Write, assign: int, pdo: int, entries: tuple[Entry, ...]) -> None:
    """The standard sequence: unassign, clear the PDO, write its entries, count them,
    assign it (ETG.6010 / CiA 301: a PDO is changed while it is not in use)."""
    write(assign, 0, b"\0")
    write(pdo, 0, b"\0")
    for k, entry in enumerate(entries, start=1):
        write(pdo, k, struct.pack("<I", entry_word(entry)))
    write(pdo, 0, bytes([len(entries)]))
    write(assign, 1, struct.pack("<H", pdo))
    write(assign, 0, b"\1")


@dataclass(frozen=True)
class DriveSetup:
    """What configuring a drive produced: its mapping, its units and how it was mapped."""

    outputs: Layout
    inputs: Layout
    scaling: Scaling
    mapped: str  # "written" or "fixed"


@dataclass(frozen=True)
class Expected:
    """What a drive's description asks of it: its units, how it holds, and the objects it maps
    beyond the needed ones: inputs (name, entry) reported as they come, outputs (name, entry,
    value) sent with that value every cycle."""

    scaling: Scaling | None = None  # None: the description says nothing of its units
    hold: str = "halt"
    inputs: tuple[tuple[str, Entry], ...] = ()
    outputs: tuple[tuple[str, Entry, int], ...] = ()


def set_up(read: Read, write: Write, *, csp_hold: bool = False, extra_rx: tuple[Entry, ...] = (),
           extra_tx: tuple[Entry, ...] = ()) -> DriveSetup:
    """In PRE-OP: map the objects a torque-controlled joint needs (and the `extra_` ones its
    description asks for), or use a fixed mapping that holds them; refuse naming the missing
    object. Raises DriveSetupError."""
    rx = RX_NEEDED + ((CSP_HOLD,) if csp_hold else ()) + extra_rx
    tx = TX_NEEDED + extra_tx
    try:
        write_mapping(write, RX_ASSIGN, RX_PDO, rx)
        write_mapping(write, TX_ASSIGN, TX_PDO, tx)
        mapped = "written"
    except ObjectError as e:
        if e.code not in (0x06010002, UNSUPPORTED_ACCESS, 0x08000022):  # read only, unsupported: a fixed mapping
            raise DriveSetupError(f"refused the mapping: {e}") from None
        mapped = "fixed"
    try:
        outputs, inputs = read_mapping(read, RX_ASSIGN), read_mapping(read, TX_ASSIGN)
    except ObjectError as e:
        raise DriveSetupError(f"cannot read its mapping back: {e}") from None
    missing = outputs.missing(rx) + inputs.missing(tx)
    if missing:
        raise DriveSetupError(f"its {mapped} mapping lacks {lacking(missing)}")
    return DriveSetup(outputs, inputs, read_scaling(read), mapped)


def lacking(missing: list[Entry]) -> str:
    """What a mapping lacks, for a message: '0x6071:00 (target torque) (16 bits) and 1 more'."""
    i, s, bits = missing[0]
    return f"{object_name(i, s)} ({bits} bits)" + (f" and {len(missing) - 1} more" if len(missing) > 1 else "")


#: fault resets a master tries before it says the drive stays in fault
FAULT_RESETS = 3


class Cia402Joint:
    """The master's side of one drive, cycle by cycle: its inputs scaled to SI, and the
    outputs that walk it to "operation enabled", command its torque, or hold it the way
    its description says. A drive that leaves "operation enabled" is remembered until the
    bus poll reports it (`dropped`)."""

    def __init__(self, setup: DriveSetup, scaling: Scaling, hold: str = "halt",
                 inputs: tuple[tuple[str, Entry], ...] = (), outputs: tuple[tuple[str, Entry, int], ...] = ()) -> None:
        self.setup, self.scaling, self.hold_mode = setup, scaling, hold
        self._inputs = tuple((name, entry[0]) for name, entry in inputs)
        self._outputs = {entry[0]: value for _, entry, value in outputs}
        self.extras: dict[str, int] = {name: 0 for name, _ in self._inputs}  # the description's inputs, as they came
        for name, entry, value in outputs:
            try:
                setup.outputs.pack({entry[0]: value}, bytearray(setup.outputs.size))
            except struct.error:
                raise DriveSetupError(f"{name}: {value} does not fit {object_name(entry[0], entry[1])} "
                                      f"({entry_type(entry[0], entry[2])})") from None
        self.statusword = self.error_code = self.mode = self.counts = 0
        self._control = 0
        self._hold_at: int | None = None  # position (increments) a position-mode hold keeps
        self.resets = 0  # fault resets since the drive was last enabled
        self.engaged = False  # the runtime has commanded a torque since the drive was set up
        self.dropped = ""  # why it left operation enabled, until the poll takes it

    @property
    def state(self) -> str:
        """The drive's state as its last statusword says."""
        return state_of(self.statusword)

    def inputs(self, data: bytes) -> tuple[float, float, float]:
        """(position rad, velocity rad/s, torque N m) at the output, from this cycle's inputs."""
        values = self.setup.inputs.unpack(data)
        before, self.statusword = self.state, values[STATUSWORD]
        self.error_code, self.mode, self.counts = values[ERROR_CODE], values[MODES_DISPLAY], values[POSITION]
        for name, index in self._inputs:
            self.extras[name] = values[index]
        now = self.state
        if now in (ENABLED, SWITCHED_ON):
            self.resets = 0
        elif before == ENABLED and not (self.hold_mode == "quick_stop" and self._control & 0x0F == QUICK_STOP):
            self.dropped = f"the drive left operation enabled, now {self.describe()}"
        s = self.scaling
        return s.position(self.counts), s.position(values[VELOCITY]), s.torque(values[TORQUE])

    def describe(self) -> str:
        """Its state by name, with the error code (0x603F) when it has one."""
        if not self.error_code:
            return f'"{self.state}"'
        return f'"{self.state}", error code 0x{self.error_code:04X} ({error_meaning(self.error_code)})'

    def stuck(self) -> str:
        """Why it cannot be enabled ('' while it can)."""
        if self.state == FAULT and self.resets >= FAULT_RESETS:
            return f"the drive stays in fault after {FAULT_RESETS} fault resets ({self.describe()})"
        return ""

    def outputs(self, tau: float, hold: bool) -> bytes:
        """This cycle's outputs. Until the runtime first commands a torque the drive waits in
        "switched on" (its brake holds; a master that stalls meanwhile trips nothing); then
        torque in CST while enabled, the hold its description names, or the next step
        towards "operation enabled"."""
        state, target, torque, mode = self.state, self.counts, 0, CST
        if not hold:
            self.engaged, self._hold_at = True, None
        if state == ENABLED and hold and self.hold_mode == "quick_stop":
            control = QUICK_STOP
        elif state == ENABLED and hold and self.hold_mode == "csp":
            self._hold_at = self.counts if self._hold_at is None else self._hold_at
            control, mode, target = ENABLE_OPERATION, CSP, self._hold_at
        elif state == ENABLED:
            control, torque = (ENABLE_OPERATION | HALT, 0) if hold else (ENABLE_OPERATION, self.scaling.permille(tau))
        elif hold and self.engaged and self.hold_mode == "quick_stop" and state in (QUICK_STOP_ACTIVE, SWITCH_ON_DISABLED):
            control = QUICK_STOP  # held as asked: it is walked up again when the hold ends
        elif state == SWITCHED_ON and not self.engaged:
            control = SWITCH_ON
        else:
            control = towards_enabled(self.statusword, self._control)
            if control == FAULT_RESET:
                if self.resets >= FAULT_RESETS:
                    control = DISABLE_VOLTAGE
                else:
                    self.resets += 1
        self._control = control
        out = bytearray(self.setup.outputs.size)
        self.setup.outputs.pack({**self._outputs, CONTROLWORD: control, MODES: mode, TARGET_TORQUE: torque,
                                 TARGET_POSITION: target}, out)
        return bytes(out)
