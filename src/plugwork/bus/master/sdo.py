"""The service tools' bus side: slave information and SDO transfers through SOEM.

SOEM does the mailbox (counter, retries, expedited, normal and segmented transfers); this
module says what went wrong in a person's terms: the slave's position, the object's index
and subindex, and the SDO abort code with its meaning.
"""

from __future__ import annotations

import logging
import struct
from dataclasses import asdict, dataclass

from ...errors import PlugworkError
from ..standard import registers as R
from ..standard import cia402
from . import drive
from ..standard.objects import ABORT_CODES, DATA_TYPES, TYPE_CODES, ObjectError, decode, encode
from ..snapshot import is_anonymous
from .soem import (STATE_NAMES, SoemError, _again, _open_enumerated, configure_clocks, dc_slaves, is_cia402, lock_clocks,
                   mailbox_protocols, map_process_data, read_register, sdo_access, sync_errors)

log = logging.getLogger(__name__)

#: what `--type` takes: the CiA 301 types by their short names
TYPE_NAMES = tuple(TYPE_CODES)
#: tries of one SDO transfer when its frames are lost
TRIES = 3


class SdoError(PlugworkError):
    """An SDO the slave refused or did not answer, named by slave, object and abort code."""


def parse_object(text: str) -> tuple[int, int]:
    """`0x6060:00` (or `0x6060`, subindex 0; both in hex, the 0x optional) -> (index, subindex)."""
    head, _, tail = text.partition(":")
    try:
        index, sub = int(head, 16), int(tail or "0", 16)
    except ValueError:
        raise SdoError(f"object {text!r}: expected INDEX:SUBINDEX in hex, like 0x6060:00") from None
    if not (0 <= index <= 0xFFFF and 0 <= sub <= 0xFF):
        raise SdoError(f"object {text!r}: index 0x0000..0xFFFF, subindex 0x00..0xFF")
    return index, sub


def parse_value(text: str, type_name: str) -> bytes:
    """A value typed on the command line, as the object's type encodes it."""
    code = TYPE_CODES[type_name]
    try:
        if type_name == "str":
            return encode(code, text)
        if type_name == "bytes":
            return bytes.fromhex(text)
        value = float(text) if type_name.startswith("f") else int(text, 0)
        return encode(code, value)
    except (ValueError, struct.error, UnicodeEncodeError) as e:
        raise SdoError(f"value {text!r} does not fit the type {type_name}: {e}") from None


def _label(position: int, index: int, sub: int) -> str:
    return f"slave {position}, object 0x{index:04X}:{sub:02X}"


def abort_text(code: int) -> str:
    """An SDO abort code and what it means."""
    return f"0x{code:08X}: {ABORT_CODES.get(code, 'unknown abort code')}"


@dataclass(frozen=True)
class SlaveInfo:
    """What `plugwork slaves` says of one slave, as the IgH master's tool and SOEM's slaveinfo do."""

    position: int
    name: str
    vendor_id: int
    product_code: int
    revision: int
    serial: int | None  # None: the unit has no serial (0 in its SII and in 0x1018:04)
    state: str
    mailbox: list[str]
    dc: bool
    outputs_bytes: int
    inputs_bytes: int
    sync_ns: int | None = None  # |system time − the reference's| after the clocks locked (None: no DC)
    dc_reference: bool = False  # the first DC slave: the time the others follow

    def json(self) -> dict:
        """As `--json` prints it."""
        return asdict(self)


@dataclass(frozen=True)
class DriveInfo:
    """What `plugwork drives` says of one CiA 402 drive (position in rad, velocity in rad/s and
    torque in N m at the joint's output, from the drive's own units)."""

    position: int
    name: str
    state: str
    statusword: int
    mode: int
    mode_name: str
    error_code: int
    position_rad: float
    velocity_rad_s: float
    torque_nm: float

    def json(self) -> dict:
        """As `--json` prints it."""
        return asdict(self)


class Bus:
    """A SOEM master on an interface, its slaves enumerated and in PRE-OP (where SDOs work;
    `info` maps the process data, which takes them to SAFE-OP, as slaveinfo does)."""

    def __init__(self, ifname: str, scan_timeout: float = 10.0) -> None:
        self.ifname = ifname
        self.master, self.snapshot = _open_enumerated(ifname, scan_timeout)

    def close(self) -> None:
        """Close the master (the slaves stay in the state they are in)."""
        self.master.close()

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def slave(self, position: int):
        """A slave by ring position (1 = the first after the master)."""
        n = len(self.master.slaves)
        if not 1 <= position <= n:
            raise SdoError(f"--slave {position}: the bus on {self.ifname} has slaves 1..{n}")
        return self.master.slaves[position - 1]

    def mailbox(self, position: int) -> list[str]:
        """The mailbox protocols a slave's SII says it speaks."""
        return mailbox_protocols(self.slave(position))

    def info(self) -> list[SlaveInfo]:
        """Every slave: identity, state, mailbox, distributed clocks, process-data sizes (as
        SOEM maps them, the way slaveinfo does: the slaves go to SAFE-OP, where SDOs work too)."""
        import pysoem

        clocks = dc_slaves(self.master)
        distributed = configure_clocks(self.master, clocks, self.snapshot, self.ifname)
        try:
            map_process_data(self.master, lambda text: log.warning("%s: %s", self.ifname, text),
                             (lambda: configure_clocks(self.master, clocks, self.snapshot, self.ifname)) if distributed else None)
        except pysoem.ConfigMapError as e:
            raise SdoError(f"{self.ifname}: the process data could not be mapped: {e}") from None
        sync: dict[int, int] = {}
        if distributed:
            try:
                lock_clocks(self.master, clocks, 20_000, self.ifname)
            except SoemError:  # what did not lock is shown as it is
                pass
            sync = {clocks[0]: 0, **sync_errors(self.master, clocks)}
        out = []
        for position, (slave, record) in enumerate(zip(self.master.slaves, self.snapshot.slaves), start=1):
            state = read_register(slave, R.AL_STATUS, "<H")[0]
            name = state & 0x0F
            out.append(SlaveInfo(position, slave.name, record.vendor_id, record.product_code, record.revision,
                                 None if is_anonymous(record.serial) else record.serial, STATE_NAMES.get(name, f"0x{name:X}") + (" + ERROR" if state & R.AL_ERROR else ""),
                                 self.mailbox(position), position - 1 in clocks, len(slave.output), len(slave.input),
                                 sync.get(position - 1), distributed and position - 1 == clocks[0]))
        return out

    def pdos(self, position: int) -> list:
        """The process data a slave maps, entry by entry: a CoE slave's assigned PDOs (0x1C12,
        0x1C13) from its object dictionary, another's from its SII (what SOEM maps for it)."""
        from ..standard.sii import Pdo, PdoEntry, pdos

        slave = self.slave(position)
        if is_cia402(slave):
            read, _ = self.access(position)
            return [Pdo(direction, pdo, sm, tuple(PdoEntry(i, sub, bits, cia402.entry_type(i, bits)) for i, sub, bits in entries))
                    for direction, assign, sm in (("outputs", cia402.RX_ASSIGN, 2), ("inputs", cia402.TX_ASSIGN, 3))
                    for pdo, entries in cia402.assigned_pdos(read, assign)]
        pairs: dict[int, int] = {}

        def word(address: int) -> int:
            base = address & ~1
            if base not in pairs:
                pairs[base] = struct.unpack("<I", _again(lambda: slave.eeprom_read(base)))[0]
            return (pairs[base] >> (16 * (address & 1))) & 0xFFFF

        try:
            return pdos(word)
        except ValueError as e:
            raise SdoError(f"slave {position}: {e}") from None

    def access(self, position: int):
        """(read, write) of a slave's objects (SOEM does the mailbox: counter, expedited, normal
        and segmented transfers; a transfer whose frames were lost is tried again with the next
        counter, an abort is final), each error naming the slave, the object and the abort code."""
        read, write = sdo_access(self.slave(position), TRIES)

        def named(call, index, sub, *data):
            try:
                return call(index, sub, *data)
            except ObjectError as e:
                raise SdoError(f"{_label(position, index, sub)}: the slave aborted the transfer: {abort_text(e.code)}") from None
            except SoemError as e:
                raise SdoError(f"{_label(position, index, sub)}: {e}") from None

        return (lambda index, sub: named(read, index, sub)), (lambda index, sub, data: named(write, index, sub, data))

    def drives(self) -> list["DriveInfo"]:
        """Every CiA 402 drive: its state, statusword, mode, error code, and where it stands in SI."""
        out = []
        for position, slave in enumerate(self.master.slaves, start=1):
            if not is_cia402(slave):
                continue
            read, _ = self.access(position)
            value = lambda index, size, signed=False: int.from_bytes(read(index, 0)[:size], "little", signed=signed)  # noqa: E731
            try:
                scaling = drive.read_scaling(read)
            except drive.DriveSetupError as e:
                raise SdoError(f"slave {position}: {e}") from None
            status, mode = value(cia402.STATUSWORD, 2), value(cia402.MODES_DISPLAY, 1, True)
            out.append(DriveInfo(position, slave.name, cia402.state_of(status), status, mode,
                                 cia402.MODE_NAMES.get(mode, "manufacturer specific" if mode < 0 else "reserved"),
                                 value(cia402.ERROR_CODE, 2), scaling.position(value(cia402.POSITION, 4, True)),
                                 scaling.position(value(cia402.VELOCITY, 4, True)),
                                 scaling.torque(value(cia402.TORQUE, 2, True))))
        return out

    def _coe(self, position: int, index: int, sub: int):
        slave = self.slave(position)
        if "CoE" not in self.mailbox(position):
            raise SdoError(f"{_label(position, index, sub)}: the slave has no CoE mailbox (its SII names none)")
        return slave

    def upload(self, position: int, index: int, sub: int, type_name: str | None = None):
        """Read an object (SOEM chooses expedited, normal or segmented); decoded when typed."""
        self._coe(position, index, sub)
        data = self.access(position)[0](index, sub)
        if type_name is None:
            return data
        code = TYPE_CODES[type_name]
        fmt = DATA_TYPES[code][1]
        if fmt is not None and len(data) != struct.calcsize(fmt):
            raise SdoError(f"{_label(position, index, sub)}: the slave sent {len(data)} bytes, a {type_name} has "
                           f"{struct.calcsize(fmt)}: is it of another type?")
        return decode(code, data)

    def download(self, position: int, index: int, sub: int, data: bytes) -> None:
        """Write an object."""
        self._coe(position, index, sub)
        self.access(position)[1](index, sub, data)


__all__ = ["Bus", "SdoError", "SlaveInfo", "SoemError", "TYPE_NAMES", "abort_text", "parse_object", "parse_value"]
