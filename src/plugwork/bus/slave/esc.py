"""A model of one EtherCAT slave controller: register space, SII EEPROM, port links.

The same model serves the in-process virtual bus and (later) the network emulator, so
everything a master learns comes from reading registers, never from Python attributes.
"""

from __future__ import annotations

import struct
import time
import zlib
from collections import deque
from dataclasses import dataclass

from ..standard import registers as R
from .cia402_device import Cia402Device, Cia402Drive
from .coe import SdoServer
from .dc_clock import DcClock
from ..standard.layout import CONTROLWORD_HALT, INPUT_FORMAT, INPUTS, OUTPUT_FORMAT, OUTPUTS, entry_bytes
from ..standard.objects import module_objects


@dataclass(frozen=True)
class SiiIdentity:
    """What a slave's SII EEPROM says it is: vendor, product, revision, serial."""

    vendor_id: int
    product_code: int
    revision: int
    serial: int
    name: str = ""
    alias: int = 0
    process_data: bool = False  # a joint drive (torque out; position, velocity, torque in) or an acting tool
    mailbox: bool = False  # a CoE mailbox (SM0/SM1) with an SDO server over its object dictionary
    serial_in_sii: bool = True  # False: the SII's serial is 0, object 0x1018:04 has it (many commercial drives)


_DC_END = R.DC_SYNC0_CYCLE + 4  # the DC registers an ESC models
#: what a master's write leaves alone: DL and AL status, the port descriptor, and the mailbox
#: sync managers' status and PDI control (they belong to the ESC and its application)
_READ_ONLY = frozenset({R.DL_STATUS, R.DL_STATUS + 1, R.AL_STATUS, R.AL_STATUS + 1, R.PORT_DESCRIPTOR}
                       | {R.SM0 + R.SM_LENGTH * k + b for k in range(2) for b in (R.SM_STATUS, R.SM_PDI_CONTROL)})
_READ_ONLY_FIRST, _READ_ONLY_LAST = min(_READ_ONLY), max(_READ_ONLY)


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


def _pdo(index: int, sm: int, entries) -> bytes:
    """(name, object, data type, bits[, subindex]) entries as an SII PDO category's."""
    head = struct.pack("<HBBBBH", index, len(entries), sm, 0, 0, 0)
    return head + b"".join(struct.pack("<HBBBBH", e[1], e[4] if len(e) > 4 else 0, 0, e[2], e[3], 0) for e in entries)


def _sync_managers(identity: SiiIdentity, drive: Cia402Device | None, tool: tuple | None) -> bytes:
    """The SII's sync manager category: the mailbox's (or none), then the process data's
    (a CiA 402 drive's at the size of its mapping as it ships, a tool's as its entries)."""
    if identity.mailbox:  # SM0 written by the master, SM1 read by it; both enabled
        sm = [struct.pack("<HHBBBB", R.MAILBOX_OUT, R.MAILBOX_SIZE, R.SM0_MAILBOX_CONTROL, 0, 1, 1),
              struct.pack("<HHBBBB", R.MAILBOX_IN, R.MAILBOX_SIZE, R.SM1_MAILBOX_CONTROL, 0, 1, 2)]
    else:
        sm = [struct.pack("<HHBBBB", 0, 0, 0, 0, 0, 0)] * 2
    if identity.process_data:
        sizes = ((l.size for l in Cia402Drive.shipped_layouts(drive)) if drive is not None
                 else (entry_bytes(tool[0]), entry_bytes(tool[1])) if tool is not None
                 else (struct.calcsize(OUTPUT_FORMAT), struct.calcsize(INPUT_FORMAT)))
        out, inp = sizes
        sm += [struct.pack("<HHBBBB", R.SM2_OUTPUTS, out, 0x64, 0, 1, 3),  # buffered, written by master
               struct.pack("<HHBBBB", R.SM3_INPUTS, inp, 0x20, 0, 1, 4)]  # buffered, read by master
    return _category(R.CAT_SM, b"".join(sm))


def _process_categories(outputs, inputs) -> bytes:
    return (
        _category(R.CAT_FMMU, bytes([1, 2, 0xFF, 0xFF]))  # FMMU0 outputs, FMMU1 inputs
        + (_category(R.CAT_TXPDO, _pdo(0x1A00, 3, inputs)) if inputs else b"")
        + _category(R.CAT_RXPDO, _pdo(0x1600, 2, outputs))
    )


def sii_image(identity: SiiIdentity, drive: Cia402Device | None = None, tool: tuple | None = None) -> bytes:
    """EEPROM content: info words 0x00-0x3F, then strings and general categories (and, for a
    drive, FMMU, sync manager and PDO categories, so that any master can map its process data;
    a CiA 402 drive's PDOs are in its object dictionary, assignable unless they are fixed)."""
    words = [0] * R.SII_FIRST_CATEGORY
    words[R.SII_ALIAS] = identity.alias
    words[R.SII_CHECKSUM] = _crc8(struct.pack("<7H", *words[:7]))
    for addr, value in (
        (R.SII_VENDOR_ID, identity.vendor_id),
        (R.SII_PRODUCT_CODE, identity.product_code),
        (R.SII_REVISION, identity.revision),
        (R.SII_SERIAL, identity.serial if identity.serial_in_sii else 0),
    ):
        words[addr], words[addr + 1] = value & 0xFFFF, value >> 16
    if identity.mailbox:
        words[R.SII_STD_RX_MAILBOX : R.SII_MAILBOX_PROTOCOL + 1] = [
            R.MAILBOX_OUT, R.MAILBOX_SIZE, R.MAILBOX_IN, R.MAILBOX_SIZE, R.MAILBOX_PROTOCOL_COE]
    words[R.SII_SIZE] = 0x0001  # (1 + 1) KiBit
    words[R.SII_VERSION] = 0x0001
    name = identity.name.encode("ascii")[:255]
    strings = bytes([1, len(name)]) + name
    # group, image, order, name string indices, a reserved byte, then CoE details (SDO only)
    coe = (R.COE_DETAILS_SDO | (0 if drive is None or drive.fixed else R.COE_DETAILS_PDO_ASSIGN | R.COE_DETAILS_PDO_CONFIG)
           | (R.COE_DETAILS_COMPLETE_ACCESS if drive is not None and drive.broken_complete_access else 0)
           if identity.mailbox else 0)
    general = bytes([0, 0, 0, 1, 0, coe]) + bytes(10)
    sm = _sync_managers(identity, drive, tool) if identity.mailbox or identity.process_data else b""
    if not identity.process_data:
        process = b""
    elif drive is None:
        process = _process_categories(*(tool or (OUTPUTS, INPUTS)))
    else:
        process = _category(R.CAT_FMMU, bytes([1, 2, 0xFF, 0xFF]))
    return (
        struct.pack(f"<{len(words)}H", *words)
        + _category(R.CAT_STRINGS, strings)
        + _category(R.CAT_GENERAL, general)
        + sm
        + process
        + struct.pack("<H", R.CAT_END)
    )


class Esc:
    """One ESC. `links[p]` is the ESC whose port 0 is plugged into port p, if any."""

    def __init__(self, implemented: tuple[int, ...], identity: SiiIdentity, label: str = "",
                 drive: Cia402Device | None = None, tool: tuple | None = None) -> None:
        """`drive`: a CiA 402 drive behind the process data; `tool`: a tool's entries
        (layout.tool_entries) instead of a joint's, for an end effector that acts."""
        self.implemented = tuple(sorted(implemented))
        self.identity = identity
        self.label = label
        self.links: dict[int, Esc] = {}
        self.upstream: tuple[Esc, int] | None = None
        if drive is not None and not (identity.mailbox and identity.process_data):
            raise ValueError(f"{label}: a CiA 402 drive needs a CoE mailbox and process data")
        self.device = drive  # a CiA 402 drive behind the process data (None: plugwork's own layout)
        self.tool = tool
        self.sii = sii_image(identity, drive, tool)
        self.refuse_op = False  # fault injection: stays in SAFE-OP with an error
        self.objects = (module_objects(identity.vendor_id, identity.product_code, identity.revision, identity.serial,
                                       identity.name) if identity.mailbox else None)
        self.power_up()

    def power_up(self) -> None:
        """Registers as at power-on: INIT, station address 0, no FMMU or sync manager set."""
        self.outputs_written = False  # set when process data reached the outputs (the watchdog's trigger)
        self.watchdog_set = False  # set when the master wrote the watchdog's time (it starts counting again)
        identity = self.identity
        self.mem = bytearray(R.REGISTER_SPACE)
        self.clock = DcClock(self.mem, zlib.crc32(self.label.encode()) ^ identity.serial, time.monotonic_ns())
        descriptor = sum(0b11 << (2 * p) for p in self.implemented)
        self.mem[R.TYPE : R.PORT_DESCRIPTOR + 1] = bytes([0x11, 0x01, 0, 0, 8, 8, 8, descriptor])
        struct.pack_into("<H", self.mem, R.FEATURES, 0x01FC)
        struct.pack_into("<H", self.mem, R.STATION_ALIAS, identity.alias)
        struct.pack_into("<H", self.mem, R.AL_STATUS, R.AL_INIT)
        struct.pack_into("<H", self.mem, R.WATCHDOG_DIVIDER, 2498)  # 100 us units
        struct.pack_into("<H", self.mem, R.WATCHDOG_TIME_PD, 1000)  # 100 ms, the ESC default
        # the mailbox's SDO server keeps the object dictionary (it lives in the slave's memory,
        # which a power cycle does not clear); what is in flight is lost
        self.sdo = SdoServer(self.objects, R.MAILBOX_SIZE, self._broken_ca) if self.objects is not None else None
        self._replies: deque[bytes] = deque()  # responses waiting for the read mailbox
        self._last_reply = b""
        # a drive's settings are volatile: at power-up it has its shipped mapping and no fault
        self.drive = (Cia402Drive(self.device, self.objects, self.al_state, self.emergency)
                      if self.device is not None else None)

    @property
    def _broken_ca(self) -> bool:
        return self.device is not None and self.device.broken_complete_access

    def take_state(self, old: "Esc") -> None:
        """Become the unit `old` modelled (the rig was rebuilt around a unit that stayed
        plugged): its registers, mailbox, objects and drive, as they are."""
        self.mem[:] = old.mem
        self.clock, self.clock.mem = old.clock, self.mem
        self.objects, self.sdo, self.device, self.sii = old.objects, old.sdo, old.device, old.sii
        self._replies, self._last_reply, self.outputs_written = old._replies, old._last_reply, old.outputs_written
        self.drive = old.drive
        if self.drive is not None:
            self.drive.rebind(self.al_state, self.emergency)

    # wiring -------------------------------------------------------------
    def plug(self, port: int, child: "Esc") -> None:
        """Connect a downstream ESC on a port (the link comes up)."""
        if port not in self.implemented or port == 0:
            raise ValueError(f"{self.label}: port {port} is not a downstream port of this ESC")
        if port in self.links:
            raise ValueError(f"{self.label}: port {port} is already in use")
        self.links[port] = child
        child.upstream = (self, port)

    def unplug(self, port: int) -> "Esc":
        """Disconnect a port (the link goes down)."""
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
        """Read registers, as a datagram does."""
        if address < 0 or address + length > R.REGISTER_SPACE:
            raise ValueError(f"{self.label}: register read 0x{address:04X}+{length} outside the ESC")
        if address <= R.DL_STATUS + 1 and address + length > R.DL_STATUS:
            self._refresh()
        if address < _DC_END and address + length > R.DC_RECEIVE_TIME:
            self.clock.refresh(address, length)
        data = bytes(self.mem[address : address + length])
        lo, hi = self._sm_area(1)
        if self.sdo is not None and lo < hi and address < hi <= address + length:
            self._mailbox_read()  # the master read the last byte: the read mailbox is empty
        return data

    def serves(self, address: int, length: int, write: bool) -> bool:
        """Whether a datagram's access is taken (a working counter): a mailbox refuses a
        write while it is full and a read while it is empty, as an ESC's sync manager does."""
        if self.sdo is None:
            return True
        sm = 0 if write else 1
        lo, hi = self._sm_area(sm)
        if lo >= hi or address >= hi or address + length <= lo:
            return True
        full = bool(self.mem[R.SM0 + R.SM_LENGTH * sm + R.SM_STATUS] & R.SM_MAILBOX_FULL)
        return not full if write else full

    def write(self, address: int, data: bytes) -> None:
        """Write registers, as a datagram does (the AL control and EEPROM interfaces act on it)."""
        if address < 0 or address + len(data) > R.REGISTER_SPACE:
            raise ValueError(f"{self.label}: register write 0x{address:04X}+{len(data)} outside the ESC")
        end = address + len(data)
        repeat_before = self.mem[R.SM0 + R.SM_LENGTH + R.SM_ACTIVATE] & R.SM_REPEAT
        if address > _READ_ONLY_LAST or end <= _READ_ONLY_FIRST:
            self.mem[address:end] = data
        else:
            for i, byte in enumerate(data):
                if address + i not in _READ_ONLY:
                    self.mem[address + i] = byte
        if address <= R.WATCHDOG_TIME_PD + 1 and end > R.WATCHDOG_TIME_PD:
            self.watchdog_set = True
        if address <= R.EEPROM_CONTROL + 1 and address + len(data) > R.EEPROM_CONTROL:
            self._eeprom_command()
        if address < _DC_END and address + len(data) > R.DC_RECEIVE_TIME:
            self.clock.written(address, data)
        if self.sdo is not None:
            self._mailbox_written(address, len(data), repeat_before)
        if address <= R.AL_CONTROL and address + len(data) > R.AL_CONTROL:
            control = self.mem[R.AL_CONTROL]
            self._al_request(control & 0x0F, bool(control & R.AL_ACKNOWLEDGE))

    def _al_request(self, state: int, acknowledged: bool = False) -> None:
        """The AL state machine: INIT -> PRE-OP -> SAFE-OP -> OP, one step up at a time. An
        error indication stays until the master acknowledges it (AL control bit 4): until
        then no request goes up (ETG.1000.6); one down is taken, as commercial slaves do."""
        status = self.mem[R.AL_STATUS]
        current = status & 0x0F
        order = {R.AL_INIT: 0, R.AL_PREOP: 1, R.AL_SAFEOP: 2, R.AL_OP: 3}
        if state not in order:
            return
        if status & R.AL_ERROR and not acknowledged and order[state] >= order.get(current, 0):
            return
        if state == R.AL_INIT and self.sdo is not None:  # the mailbox starts afresh: counter, replies, buffers
            self.sdo = SdoServer(self.objects, R.MAILBOX_SIZE, self._broken_ca)
            self._replies.clear()
            self._set_full(1, False)
        if order[state] > order.get(current, 0) + 1:
            self._al_error(current, 0x0011)  # invalid requested state change
        elif state == R.AL_OP and self.refuse_op:
            self._al_error(R.AL_SAFEOP, R.SYNC_MANAGER_WATCHDOG)
        elif state == R.AL_SAFEOP and current == R.AL_PREOP and self.drive is not None and (
                code := self.drive.check_sync_managers(self._sm_length(2), self._sm_length(3), self.clock.sync0_cycle_ns)):
            self._al_error(R.AL_PREOP, code)  # the sync managers do not fit the mapping
        else:
            struct.pack_into("<HxxH", self.mem, R.AL_STATUS, state, 0)
            if state != R.AL_OP and self.drive is not None:
                self.drive.leave_op()

    def _al_error(self, state: int, code: int) -> None:
        struct.pack_into("<HxxH", self.mem, R.AL_STATUS, state | R.AL_ERROR, code)

    def logical(self, cmd: int, address: int, data: bytearray) -> int:
        """LRD / LWR / LRW through the FMMUs; returns this slave's working-counter increment."""
        read = wrote = False
        end = address + len(data)
        for k in range(8):
            ls, length, _, _, phys, _, kind, active = struct.unpack_from("<IHBBHBBB", self.mem, R.FMMU0 + 16 * k)
            if not active & 1 or length == 0:
                continue
            lo, hi = max(address, ls), min(end, ls + length)
            if lo >= hi:
                continue
            p = phys + (lo - ls)
            if kind & 1 and cmd in (10, 12):  # read FMMU: inputs go out to the master
                data[lo - address : hi - address] = self.mem[p : p + hi - lo]
                read = True
            if kind & 2 and cmd in (11, 12):  # write FMMU: outputs come in from the master
                self.mem[p : p + hi - lo] = data[lo - address : hi - address]
                wrote = self.outputs_written = True
        if cmd == 12:
            return read + 2 * wrote
        return int(read or wrote)

    def outputs(self) -> tuple[float, int]:
        """(torque reference, controlword) as the master last wrote them (plugwork's layout)."""
        return struct.unpack_from(OUTPUT_FORMAT, self.mem, R.SM2_OUTPUTS)

    def _sm_length(self, sm: int) -> int:
        base = R.SM0 + R.SM_LENGTH * sm
        return struct.unpack_from("<H", self.mem, base + 2)[0] if self.mem[base + R.SM_ACTIVATE] & 0x01 else 0

    def drive_cycle(self, commanded: bool, watchdog_ran_out: bool) -> tuple[float, bool]:
        """The drive's answer to this cycle's outputs: (torque at the output in N m, hold).
        Plugwork's layout holds below OP, on the halt bit, before the first outputs and when
        the watchdog ran out; a CiA 402 drive as its state machine says. A watchdog that runs
        out in OP takes the slave to SAFE-OP with an error (0x001B), as commercial slaves do:
        the master must acknowledge it before it asks for OP again."""
        if self.drive is not None:
            rx = self.drive.rx
            out = self.drive.cycle(bytes(self.mem[R.SM2_OUTPUTS : R.SM2_OUTPUTS + rx.size]), commanded,
                                   watchdog_ran_out)
        else:
            tau, control = self.outputs()
            out = tau, self.al_state() != R.AL_OP or bool(control & CONTROLWORD_HALT) or not commanded or watchdog_ran_out
        self.mem[R.WATCHDOG_STATUS_PD] = 0 if watchdog_ran_out else 1
        if watchdog_ran_out and self.al_state() == R.AL_OP:
            self._al_error(R.AL_SAFEOP, R.SYNC_MANAGER_WATCHDOG)
            if self.drive is not None:
                self.drive.leave_op()
        return out

    def drive_measured(self, q: float, v: float, tau: float) -> None:
        """The joint as the drive measures it, into the inputs the master reads next."""
        if self.drive is None:
            self.set_inputs(struct.pack(INPUT_FORMAT, q, v, tau))
            return
        inputs = bytearray(self.drive.tx.size)
        self.drive.measured(q, v, tau, inputs)
        self.set_inputs(bytes(inputs))

    def tool_output(self) -> bytes:
        """A tool's outputs as the master last wrote them."""
        return bytes(self.mem[R.SM2_OUTPUTS : R.SM2_OUTPUTS + entry_bytes(self.tool[0])])

    def al_state(self) -> int:
        """The application-layer state (INIT, PRE-OP, SAFE-OP, OP)."""
        return self.mem[R.AL_STATUS] & 0x0F

    def watchdog_s(self) -> float:
        """The process-data watchdog time the master set (0: off)."""
        divider, time_pd = struct.unpack_from("<H", self.mem, R.WATCHDOG_DIVIDER)[0], struct.unpack_from("<H", self.mem, R.WATCHDOG_TIME_PD)[0]
        return (divider + 2) * 40e-9 * time_pd

    def set_inputs(self, values: bytes) -> None:
        """The process-data inputs the master reads next."""
        self.mem[R.SM3_INPUTS : R.SM3_INPUTS + len(values)] = values

    # the mailbox (a CoE slave) ------------------------------------------------
    def _sm_area(self, sm: int) -> tuple[int, int]:
        """[start, end) of an enabled mailbox sync manager's buffer (empty when it is off)."""
        base = R.SM0 + R.SM_LENGTH * sm
        start, length = struct.unpack_from("<HH", self.mem, base)
        if not self.mem[base + R.SM_ACTIVATE] & 0x01 or self.mem[base + 4] & 0x03 != 0x02:
            return 0, 0
        return start, start + length

    def _set_full(self, sm: int, full: bool) -> None:
        status = R.SM0 + R.SM_LENGTH * sm + R.SM_STATUS
        self.mem[status] = (self.mem[status] | R.SM_MAILBOX_FULL) if full else (self.mem[status] & ~R.SM_MAILBOX_FULL & 0xFF)

    def _mailbox_written(self, address: int, length: int, repeat_before: int) -> None:
        lo, hi = self._sm_area(0)
        if lo < hi and address < hi <= address + length and self.al_state() in (R.AL_PREOP, R.AL_SAFEOP, R.AL_OP):
            self._set_full(0, True)  # the master wrote the last byte: the application takes the mailbox
            request = bytes(self.mem[lo:hi])
            self._set_full(0, False)
            reply = self.sdo.handle(request)
            if reply is not None:
                self._replies.append(reply)
                self._deliver()
        activate = R.SM0 + R.SM_LENGTH + R.SM_ACTIVATE
        if self.mem[activate] & R.SM_REPEAT != repeat_before:  # the master asks for the last reply again
            if self._last_reply:
                self._replies.appendleft(self._last_reply)
                self._set_full(1, False)
                self._deliver()
            control = R.SM0 + R.SM_LENGTH + R.SM_PDI_CONTROL
            self.mem[control] = (self.mem[control] & ~R.SM_REPEAT & 0xFF) | (self.mem[activate] & R.SM_REPEAT)

    def emergency(self, code: int, register: int, data: bytes = b"") -> None:
        """The application reports an error (CiA 301): 0x1001 takes the error register and an
        emergency message goes into the read mailbox, for the master to find."""
        if self.sdo is None:
            raise ValueError(f"{self.label}: this slave has no mailbox to send an emergency through")
        self.objects.entries[(0x1001, 0)].data = bytes([register & 0xFF])
        self._replies.append(self.sdo.emergency(code, register, data))
        self._deliver()

    def _deliver(self) -> None:
        """The next reply into the read mailbox, if it is empty."""
        lo, hi = self._sm_area(1)
        status = self.mem[R.SM0 + R.SM_LENGTH + R.SM_STATUS]
        if lo >= hi or status & R.SM_MAILBOX_FULL or not self._replies:
            return
        reply = self._replies.popleft()[: hi - lo]
        self.mem[lo:hi] = reply.ljust(hi - lo, b"\0")
        self._last_reply = reply
        self._set_full(1, True)

    def _mailbox_read(self) -> None:
        if self.mem[R.SM0 + R.SM_LENGTH + R.SM_STATUS] & R.SM_MAILBOX_FULL:
            self._set_full(1, False)
            self._deliver()

    def _eeprom_command(self) -> None:
        control = struct.unpack_from("<H", self.mem, R.EEPROM_CONTROL)[0]
        if control & R.EEPROM_CMD_READ:
            word = struct.unpack_from("<I", self.mem, R.EEPROM_ADDRESS)[0]
            chunk = self.sii[2 * word : 2 * word + 4].ljust(4, b"\xff")
            self.mem[R.EEPROM_DATA : R.EEPROM_DATA + 4] = chunk
        struct.pack_into("<H", self.mem, R.EEPROM_CONTROL, control & ~(R.EEPROM_CMD_READ | R.EEPROM_BUSY) & 0xFFFF)

    # helpers a master would implement ------------------------------------
    def read_u16(self, address: int) -> int:
        """One 16-bit register."""
        return struct.unpack("<H", self.read(address, 2))[0]

    def read_sii_u32(self, word: int) -> int:
        """Through the EEPROM interface, as SOEM does: address, read command, data."""
        self.write(R.EEPROM_ADDRESS, struct.pack("<I", word))
        self.write(R.EEPROM_CONTROL, struct.pack("<H", R.EEPROM_CMD_READ))
        return struct.unpack("<I", self.read(R.EEPROM_DATA, 4))[0]
