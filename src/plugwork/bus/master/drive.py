"""The master's side of a CiA 402 drive (IEC 61800-7-201, ETG.6010): the process data a
torque-controlled joint needs, mapping it in PRE-OP (or taking a fixed mapping that holds
it), reading the drive's units, what a description expects of a drive, and the drive cycle
by cycle: walked to "operation enabled", told its torque, held as its description says.

Pure functions and plain data over the profile (`bus.standard.cia402`): the SOEM backend
does the I/O.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Callable

from ..snapshot import SlaveRecord
from ..standard.cia402 import (CONTROLWORD, CSP, CST, DISABLE_VOLTAGE, ENABLED, ENABLE_OPERATION,
                               ENCODER_RESOLUTION, ERROR_CODE, Entry, FAULT, FAULT_RESET, GEAR_RATIO, HALT,
                               Layout, MODES, MODES_DISPLAY, POSITION, QUICK_STOP,
                               QUICK_STOP_ACTIVE, RATED_TORQUE, READY, RX_ASSIGN, RX_PDO, Read, SHUTDOWN,
                               STATUSWORD, SWITCHED_ON, SWITCH_ON, SWITCH_ON_DISABLED, Scaling,
                               TARGET_POSITION, TARGET_TORQUE, TORQUE, TX_ASSIGN, TX_PDO, VELOCITY, Write, entry_type, entry_word, object_name,
                               read_mapping, state_of, unsigned)
from ..standard.objects import UNSUPPORTED_ACCESS, ObjectError, error_meaning


def towards_enabled(statusword: int, last: int) -> int:
    """The controlword that takes a drive one step towards "operation enabled" (the
    standard's transitions 2, 3, 4; 15 from fault on a rising edge of bit 7; 12 out of
    quick stop). `last` is the controlword sent before, for the fault reset's edge."""
    state = state_of(statusword)
    if state == FAULT:
        return DISABLE_VOLTAGE if last & FAULT_RESET else FAULT_RESET
    return {SWITCH_ON_DISABLED: SHUTDOWN, READY: SWITCH_ON, SWITCHED_ON: ENABLE_OPERATION,
            ENABLED: ENABLE_OPERATION}.get(state, DISABLE_VOLTAGE)


RX_NEEDED: tuple[Entry, ...] = ((CONTROLWORD, 0, 16), (MODES, 0, 8), (TARGET_TORQUE, 0, 16))
TX_NEEDED: tuple[Entry, ...] = ((STATUSWORD, 0, 16), (MODES_DISPLAY, 0, 8), (POSITION, 0, 32), (VELOCITY, 0, 32),
                                (TORQUE, 0, 16), (ERROR_CODE, 0, 16))
CSP_HOLD: Entry = (TARGET_POSITION, 0, 32)
class DriveSetupError(Exception):
    """A drive that cannot be set up as a torque-controlled joint (the message names the object)."""


def read_scaling(read: Read) -> Scaling:
    """The drive's own units (its objects 0x608F, 0x6091, 0x6076)."""
    try:
        increments, revolutions = unsigned(read(ENCODER_RESOLUTION, 1), 4), unsigned(read(ENCODER_RESOLUTION, 2), 4)
        motor, shaft = unsigned(read(GEAR_RATIO, 1), 4), unsigned(read(GEAR_RATIO, 2), 4)
        rated = unsigned(read(RATED_TORQUE, 0), 4)
    except ObjectError as e:
        raise DriveSetupError(f"cannot read its units: {e}") from None
    if not (increments and revolutions and motor and shaft and rated):
        raise DriveSetupError(f"its units are not set (0x608F {increments}/{revolutions}, 0x6091 {motor}/{shaft}, "
                              f"0x6076 {rated} mN m)")
    return Scaling(increments // revolutions, motor / shaft, rated / 1000)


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
            elif control == ENABLE_OPERATION and hold:
                # enabled, halted: the walk may end in "operation enabled" while the runtime holds
                # (the statusword it goes by may be some cycles old: frames with a wrong working
                # counter bring no inputs), and an enabled drive without the halt bit applies the
                # target torque, 0 here, while the joint falls
                control |= HALT
        self._control = control
        out = bytearray(self.setup.outputs.size)
        self.setup.outputs.pack({**self._outputs, CONTROLWORD: control, MODES: mode, TARGET_TORQUE: torque,
                                 TARGET_POSITION: target}, out)
        return bytes(out)


def catalog_entry(catalog, slave: SlaveRecord):
    """The catalog's description of a slave on the bus, by its identity (None if it has none);
    a LiveCatalog as it is now."""
    now = catalog.current() if hasattr(catalog, "current") else catalog
    return now.find(slave.vendor_id, slave.product_code, slave.revision)


def cia402_expectation(catalog) -> Callable[[SlaveRecord], Expected | None]:
    """What the catalog says of each CiA 402 drive on a bus (SOEM backend's `expect`): its
    units, how it holds and what more it maps, by the slave's product code (None where it
    says nothing)."""
    def expect(slave: SlaveRecord) -> Expected | None:
        desc = catalog_entry(catalog, slave)
        joint = desc.joint if desc is not None else None
        if joint is None or joint.drive.cia402 is None:
            return None
        c = joint.drive.cia402
        return Expected(Scaling.of_joint(joint), c.hold,
                        tuple((o.name, (o.object, o.subindex, o.bits)) for o in c.inputs),
                        tuple((o.name, (o.object, o.subindex, o.bits), o.value) for o in c.outputs))

    return expect
