"""An emulated CiA 402 servo drive (IEC 61800-7-201, ETG.6010): the application behind a
joint module's ESC, written from the profile, not from plugwork's master.

Its object dictionary holds the profile's objects and an assignable PDO mapping (or a fixed
one, as some drives have); the mapping is checked against the sync managers the master set
before SAFE-OP (AL status 0x001D / 0x001E otherwise, as commercial drives answer). In OP the
controlword walks the state machine; in "operation enabled" and cyclic synchronous torque
mode the drive applies the target torque, otherwise it holds the joint (its brake and its
own position loop, `sim.drives`). A process-data watchdog that runs out in "operation
enabled" is a fault (0x8130, an emergency through the mailbox); leaving OP switches the
power stage off in order ("switch on disabled").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..standard import cia402 as P
from ..standard import sync as D
from ..standard.objects import I8, I16, I32, U8, U16, U32, ObjectDictionary, ObjectError

#: the drive's default mapping, as drives ship (position control); a torque joint remaps it
DEFAULT_RX: tuple[P.Entry, ...] = ((P.CONTROLWORD, 0, 16), (P.TARGET_POSITION, 0, 32))
DEFAULT_TX: tuple[P.Entry, ...] = ((P.STATUSWORD, 0, 16), (P.POSITION, 0, 32))
#: a fixed mapping with everything a torque joint needs (in another order, with padding)
FIXED_RX: tuple[P.Entry, ...] = ((P.CONTROLWORD, 0, 16), (P.TARGET_TORQUE, 0, 16), (P.TARGET_POSITION, 0, 32),
                                 (P.MODES, 0, 8), (0, 0, 8))
FIXED_TX: tuple[P.Entry, ...] = ((P.STATUSWORD, 0, 16), (P.POSITION, 0, 32), (P.VELOCITY, 0, 32), (P.TORQUE, 0, 16),
                                 (P.ERROR_CODE, 0, 16), (P.MODES_DISPLAY, 0, 8), (0, 0, 8))
MAX_ENTRIES = 8
WATCHDOG_FAULT = 0x8130  # CiA 301: life guard / heartbeat error (the master's outputs stopped)
#: objects the mapping may hold, with their data types
MAPPABLE_RX = {P.CONTROLWORD: U16, P.MODES: I8, P.TARGET_TORQUE: I16, P.TARGET_POSITION: I32, P.MAX_TORQUE: U16,
               P.TORQUE_OFFSET: I16}
MAPPABLE_TX = {P.STATUSWORD: U16, P.MODES_DISPLAY: I8, P.POSITION: I32, P.VELOCITY: I32, P.TORQUE: I16,
               P.ERROR_CODE: U16, P.CURRENT: I16, P.DIGITAL_INPUTS: U32}
MAX_TORQUE_DEFAULT = 3000  # 0x6072 at power-up, thousandths of the rated torque (300 %, a common peak)
SM_OUTPUTS_WRONG, SM_INPUTS_WRONG = 0x001D, 0x001E  # AL status codes: invalid output / input configuration
DC_INVALID_SYNC, DC_INVALID_CYCLE = 0x0030, 0x0035  # AL status codes: invalid DC SYNC configuration / cycle time
MIN_CYCLE_NS = 125_000  # the shortest SYNC0 cycle the drive runs (0x1C32:05)


@dataclass(frozen=True)
class Cia402Device:
    """What kind of drive a module carries: its units and its quirks (for tests and faults)."""

    scaling: P.Scaling
    fixed_mapping: bool = False
    lacks: tuple[int, ...] = ()  # objects this drive does not have (a fixed mapping without them)
    # it advertises SDO complete access (SII CoE details) and answers it wrongly: a response whose
    # index and subindex are zero, as some firmware does
    broken_complete_access: bool = False

    @property
    def fixed(self) -> bool:
        """Whether its mapping is fixed (a drive lacking objects has a fixed one without them)."""
        return self.fixed_mapping or bool(self.lacks)


class Cia402Drive:
    """One drive's application: its objects, its state machine, its process image."""

    def __init__(self, device: Cia402Device, od: ObjectDictionary, al_state: Callable[[], int],
                 emergency: Callable[[int, int], None]) -> None:
        self.device, self.od, self._al_state, self._emergency = device, od, al_state, emergency
        s = device.scaling
        od.add(0x1000, 0, U32, 0x00020000 | P.PROFILE)  # servo drive, CiA 402
        od.record(0x1C00, U8, [1, 2, 3, 4])  # mailbox out, mailbox in, process data out, in
        od.add(P.ERROR_CODE, 0, U16, 0)
        od.add(P.CONTROLWORD, 0, U16, 0, access="rw")
        od.add(P.STATUSWORD, 0, U16, 0)
        od.add(P.QUICK_STOP_OPTION, 0, I16, 2, access="rw")  # quick stop ramp, then switch on disabled
        od.add(P.HALT_OPTION, 0, I16, 1, access="rw")  # slow down, stay in operation enabled
        od.add(P.MODES, 0, I8, 0, access="rw")
        od.add(P.MODES_DISPLAY, 0, I8, 0)
        od.add(P.POSITION, 0, I32, 0)
        od.add(P.VELOCITY, 0, I32, 0)
        if P.TARGET_TORQUE not in device.lacks:
            od.add(P.TARGET_TORQUE, 0, I16, 0, access="rw")
        od.add(P.RATED_TORQUE, 0, U32, round(s.rated_torque * 1000))
        od.add(P.TORQUE, 0, I16, 0)
        od.add(P.TARGET_POSITION, 0, I32, 0, access="rw")
        od.add(P.MAX_TORQUE, 0, U16, MAX_TORQUE_DEFAULT, access="rw")
        od.add(P.TORQUE_OFFSET, 0, I16, 0, access="rw")
        od.add(P.CURRENT, 0, I16, 0)  # thousandths of the rated current: here, of the rated torque
        od.add(P.DIGITAL_INPUTS, 0, U32, 0)  # bit 0 negative limit, 1 positive limit, 2 home switch, 16- the maker's
        od.record(P.ENCODER_RESOLUTION, U32, [s.counts_per_revolution, 1])
        gear = s.gear_ratio
        od.record(P.GEAR_RATIO, U32, [round(gear * 1000), 1000] if gear != int(gear) else [int(gear), 1])
        od.add(P.SUPPORTED_MODES, 0, U32, 1 << (P.CSP - 1) | 1 << (P.CSV - 1) | 1 << (P.CST - 1))
        access = "ro" if device.fixed else "rw"
        rx, tx = (layout.entries for layout in self.shipped_layouts(device))
        for pdo, entries in ((P.RX_PDO, rx), (P.TX_PDO, tx)):
            od.add(pdo, 0, U8, len(entries), access=access)
            for k in range(1, MAX_ENTRIES + 1):
                od.add(pdo, k, U32, P.entry_word(entries[k - 1]) if k <= len(entries) else 0, access=access)
        od.record(P.RX_ASSIGN, U16, [P.RX_PDO], access=access)
        od.record(P.TX_ASSIGN, U16, [P.TX_PDO], access=access)
        for key in ((P.RX_ASSIGN, 0), (P.TX_ASSIGN, 0)):
            od.entries[key].access = access
        for index in (D.SM_OUTPUT_PARAMETER, D.SM_INPUT_PARAMETER):  # ETG.1020: free run until a master asks
            od.add(index, 0, U8, 0x20)
            od.add(index, D.SYNC_MODE, U16, D.FREE_RUN, access="rw")
            od.add(index, D.CYCLE_TIME, U32, 0)
            od.add(index, D.SYNC_MODES_SUPPORTED, U16, 0x0007)  # free run, SM synchronous, DC SYNC0
            od.add(index, D.MIN_CYCLE_TIME, U32, MIN_CYCLE_NS)
        od.guard = self._guard
        self.sticky = False  # a fault that a reset does not clear
        self._last_control = 0
        self.state = P.SWITCH_ON_DISABLED  # "not ready to switch on" passes by itself at power-up
        self.layouts()

    @property
    def state(self) -> str:
        """The state machine's state, by the profile's name."""
        return self._state

    @state.setter
    def state(self, value: str) -> None:
        """A new state shows at once in the statusword object (an SDO reads it in any AL state)."""
        self._state = value
        self._set(P.STATUSWORD, self.statusword())

    def _set(self, index: int, value: int) -> None:
        """The application writes one of its objects (at its own width; signed but for the unsigned ones)."""
        entry = self.od.entries[(index, 0)]
        entry.data = value.to_bytes(len(entry.data), "little", signed=index not in P.UNSIGNED)

    def switch_inputs(self, bits: int) -> None:
        """What its digital inputs (0x60FD) see: bit 0 negative limit, 1 positive limit, 2 home."""
        self._set(P.DIGITAL_INPUTS, bits)

    def rebind(self, al_state: Callable[[], int], emergency: Callable[[int, int], None]) -> None:
        """The ESC model it runs on was rebuilt (the rig changed around it)."""
        self._al_state, self._emergency = al_state, emergency

    @staticmethod
    def shipped_layouts(device: Cia402Device) -> tuple[P.Layout, P.Layout]:
        """The mapping the drive has at power-up: (outputs, inputs)."""
        if device.fixed:
            return P.Layout(tuple(e for e in FIXED_RX if e[0] not in device.lacks)), P.Layout(FIXED_TX)
        return P.Layout(DEFAULT_RX), P.Layout(DEFAULT_TX)

    # the object dictionary's rules for the mapping -------------------------------------------
    def _guard(self, index: int, sub: int, data: bytes) -> None:
        """What a drive refuses of a download (ETG.6010: mapping only in PRE-OP, a PDO only
        while it is not assigned, only mappable objects)."""
        mapping = index in (P.RX_PDO, P.TX_PDO, P.RX_ASSIGN, P.TX_ASSIGN)
        if mapping and self._al_state() != 0x02:
            raise ObjectError(0x08000022)  # not in the present device state
        value = int.from_bytes(data, "little")
        if index in (P.RX_PDO, P.TX_PDO):
            assign = P.RX_ASSIGN if index == P.RX_PDO else P.TX_ASSIGN
            if self.od.value(assign, 0):
                raise ObjectError(0x06010003 if sub else 0x08000022)  # assigned: unassign first
            if sub == 0:
                if value > MAX_ENTRIES:
                    raise ObjectError(0x06090031)
                table = MAPPABLE_RX if index == P.RX_PDO else MAPPABLE_TX
                for k in range(1, value + 1):
                    i, s, bits = P.entry_of(self.od.value(index, k))
                    if i and (i not in table or s != 0 or bits != _bits(table[i])):
                        raise ObjectError(0x06040041)  # cannot be mapped
            elif self.od.value(index, 0):
                raise ObjectError(0x06010003)  # subindex 0 must be 0 for write access
        elif index in (P.RX_ASSIGN, P.TX_ASSIGN) and sub == 1:
            if value != (P.RX_PDO if index == P.RX_ASSIGN else P.TX_PDO):
                raise ObjectError(0x06090030)  # value range exceeded: no such PDO for this sync manager
        elif (index, sub) == (P.MODES, 0) and value not in (0, P.CSP, P.CSV, P.CST):
            raise ObjectError(0x06090030)
        elif index in (D.SM_OUTPUT_PARAMETER, D.SM_INPUT_PARAMETER) and sub == D.SYNC_MODE:
            if self._al_state() != 0x02:
                raise ObjectError(0x08000022)  # the sync mode is chosen in PRE-OP
            if value not in (D.FREE_RUN, D.SM_SYNCHRONOUS, D.DC_SYNC0):
                raise ObjectError(0x06090030)

    def layouts(self) -> tuple[P.Layout, P.Layout]:
        """The assigned mapping: (outputs, inputs)."""
        read = lambda i, s: self.od.read(i, s)  # noqa: E731
        self.rx, self.tx = P.read_mapping(read, P.RX_ASSIGN), P.read_mapping(read, P.TX_ASSIGN)
        return self.rx, self.tx

    def check_sync_managers(self, outputs_bytes: int, inputs_bytes: int, sync0_cycle_ns: int) -> int:
        """Before SAFE-OP: the AL status code when the sync managers do not fit the mapping,
        or the sync mode asks for a SYNC0 the ESC does not run (0 if all is well)."""
        rx, tx = self.layouts()
        if outputs_bytes != rx.size:
            return SM_OUTPUTS_WRONG
        if inputs_bytes != tx.size:
            return SM_INPUTS_WRONG
        if self.od.value(D.SM_OUTPUT_PARAMETER, D.SYNC_MODE) == D.DC_SYNC0:
            if not sync0_cycle_ns:
                return DC_INVALID_SYNC  # SYNC0 asked for and not activated (or its start time passed)
            if sync0_cycle_ns < MIN_CYCLE_NS:
                return DC_INVALID_CYCLE
            for index in (D.SM_OUTPUT_PARAMETER, D.SM_INPUT_PARAMETER):
                self.od.entries[(index, D.CYCLE_TIME)].data = sync0_cycle_ns.to_bytes(4, "little")
        return 0

    # the state machine --------------------------------------------------------------------
    def fault(self, code: int, sticky: bool = False) -> None:
        """The drive finds an error: fault reaction (it holds), then "fault"; 0x603F and an emergency say which."""
        self.state, self.sticky = P.FAULT, sticky
        self._set(P.ERROR_CODE, code)
        self._emergency(code, 0x21 if code & 0xF000 == 0x8000 else 0x01)  # generic (+ device profile)

    def leave_op(self) -> None:
        """The AL state left OP: the power stage goes off in order."""
        if self.state in (P.READY, P.SWITCHED_ON, P.ENABLED, P.QUICK_STOP_ACTIVE):
            self.state = P.SWITCH_ON_DISABLED

    def cycle(self, outputs: bytes, commanded: bool, watchdog_ran_out: bool) -> tuple[float, bool]:
        """One process-data cycle: the master's outputs in (when in OP and `commanded`); returns
        (torque at the output in N m, whether the drive holds the joint)."""
        in_op = self._al_state() == 0x08
        if not in_op:
            self.leave_op()
        elif watchdog_ran_out:
            if self.state == P.ENABLED:
                self.fault(WATCHDOG_FAULT)
        elif commanded:
            values = self.rx.unpack(outputs)
            for index, value in values.items():
                self._set(index, value)
            self._command(values.get(P.CONTROLWORD, 0))
        mode = self.od.value(P.MODES, 0)
        self._set(P.MODES_DISPLAY, mode)
        # a watchdog that ran out has left "operation enabled" above
        applies = in_op and commanded and self.state == P.ENABLED and mode == P.CST and not self._last_control & P.HALT
        limit = self.od.value(P.MAX_TORQUE, 0)  # the torque demand: target + offset, within the max torque
        demand = max(-limit, min(limit, self.od.value(P.TARGET_TORQUE, 0) + self.od.value(P.TORQUE_OFFSET, 0)))
        return (self.device.scaling.torque(demand) if applies else 0.0), not applies

    def _command(self, control: int) -> None:
        """The standard's transitions, driven by the controlword."""
        edge = control & P.FAULT_RESET and not self._last_control & P.FAULT_RESET
        self._last_control = control
        s = self.state
        if s == P.FAULT:
            if edge and not self.sticky:
                self.state = P.SWITCH_ON_DISABLED  # 15
                self._set(P.ERROR_CODE, 0)
            return
        low = control & 0x0F
        if not low & 0x02:  # disable voltage: 7, 9, 10, 12
            self.state = P.SWITCH_ON_DISABLED
        elif not low & 0x04:  # quick stop (bit 2 clear)
            if s == P.ENABLED:  # 11, then by the option code
                self.state = P.QUICK_STOP_ACTIVE if self.od.value(P.QUICK_STOP_OPTION, 0) in (5, 6, 7, 8) else P.SWITCH_ON_DISABLED
            elif s in (P.READY, P.SWITCHED_ON):
                self.state = P.SWITCH_ON_DISABLED  # 7, 10
        elif low & 0x07 == 0x06:  # shutdown: 2, 6, 8
            if s in (P.SWITCH_ON_DISABLED, P.SWITCHED_ON, P.ENABLED):
                self.state = P.READY
        elif low == 0x07:  # switch on (3) / disable operation (5)
            if s in (P.READY, P.ENABLED):
                self.state = P.SWITCHED_ON
        elif low == 0x0F:  # enable operation: 4, 16 (3 + 4 at once from ready)
            if s in (P.READY, P.SWITCHED_ON, P.QUICK_STOP_ACTIVE):
                self.state = P.ENABLED

    def statusword(self) -> int:
        """The statusword of the present state: state bits, voltage, remote, target reached, follows command."""
        s = self.state
        word = P.STATUSWORD_BITS[s] | P.REMOTE
        if s in (P.SWITCHED_ON, P.ENABLED, P.QUICK_STOP_ACTIVE):
            word |= P.VOLTAGE_ENABLED
        if s == P.ENABLED:
            if self._last_control & P.HALT:
                word |= P.TARGET_REACHED
            elif self.od.value(P.MODES, 0) == P.CST:
                word |= P.FOLLOWS_COMMAND
        return word

    def measured(self, q: float, v: float, tau: float, into: bytearray) -> None:
        """The joint as the drive measures it, in its units, into its inputs."""
        s = self.device.scaling
        values = {P.STATUSWORD: self.statusword(), P.MODES_DISPLAY: self.od.value(P.MODES, 0),
                  P.POSITION: s.counts(q), P.VELOCITY: s.counts(v), P.TORQUE: s.permille(tau),
                  P.ERROR_CODE: self.od.value(P.ERROR_CODE, 0), P.CURRENT: s.permille(tau),
                  P.DIGITAL_INPUTS: self.od.value(P.DIGITAL_INPUTS, 0)}
        for index in (P.STATUSWORD, P.POSITION, P.VELOCITY, P.TORQUE, P.CURRENT):
            self._set(index, values[index])
        self.tx.pack(values, into)


def _bits(dtype: int) -> int:
    return {I8: 8, U8: 8, I16: 16, U16: 16, I32: 32, U32: 32}[dtype]

