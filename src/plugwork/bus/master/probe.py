"""plugwork's own register reader: the bus read datagram by datagram, each one retried.

Discovery needs only a few registers of every slave (DL status, port descriptor, SII
identity). SOEM's enumeration tries each of its datagrams once: on a lossy link a lost
read-back of a station address leaves a slave unaddressed, and SOEM then spends seconds
walking an EEPROM it cannot reach (measured: ~4 s per lost frame of that kind on an
11-slave ring at 5 % loss). This reader sends each datagram until its own answer comes
back, so a lost frame costs one timeout, and discovery converges within a time budget.
Process data stays with SOEM (bus.soem).
"""

from __future__ import annotations

import select
import socket
import struct
import time

from ..wire import frames as F
from ..standard import registers as R
from ..snapshot import BusSnapshot, SlaveRecord

#: the station address given to the slave at ring position n (SOEM's EC_NODEOFFSET, so the
#: addresses stay the same whichever master assigned them)
NODE_OFFSET = 0x1000
#: how long one datagram waits for its answer before it is sent again (s)
ANSWER_TIMEOUT = 0.005
#: no answer to a broadcast for this long (s) means no slave is there
SILENCE_S = 1.0
#: sends of a datagram whose working counter is not the one slave's it addresses
WKC_TRIES = 3
#: SOEM's master MAC (locally administered bit clear); ESCs set that bit in the answer
MASTER_MAC = bytes.fromhex("010101010101")


class Unsettled(Exception):
    """This reading of the bus is not to be believed (lost answers until the deadline, or
    registers that do not fit together); read it again."""


class NoAnswer(Unsettled):
    """No slave answered at all."""


class RawPort:
    """One raw Ethernet socket for EtherCAT frames, one datagram per frame."""

    def __init__(self, ifname: str) -> None:
        self.sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(F.ETHERTYPE))
        try:
            self.sock.bind((ifname, F.ETHERTYPE))
        except OSError:
            self.sock.close()
            raise
        self.header = b"\xff" * 6 + MASTER_MAC + struct.pack(">H", F.ETHERTYPE)
        self.index = 0
        self.frames = self.lost = 0

    def close(self) -> None:
        """Close the raw socket."""
        self.sock.close()

    def exchange(self, cmd: int, adp: int, ado: int, data: bytes, deadline: float) -> F.Datagram:
        """Send one datagram until its answer comes back; raises Unsettled at `deadline`."""
        while True:
            self.index = (self.index + 1) & 0xFF
            sent = F.Datagram(cmd, self.index, (ado << 16) | (adp & 0xFFFF), bytearray(data), 0)
            self.sock.send(F.build(self.header, [sent]))
            self.frames += 1
            answer = self._answer(sent, min(deadline, time.monotonic() + ANSWER_TIMEOUT))
            if answer is not None:
                return answer
            self.lost += 1
            if time.monotonic() >= deadline:
                raise Unsettled(f"{F.NAMES[cmd]} 0x{ado:04X} at 0x{adp:04X}: no answer before the deadline "
                                f"({self.lost} of {self.frames} frames lost)")

    def _answer(self, sent: F.Datagram, until: float) -> F.Datagram | None:
        while True:
            left = until - time.monotonic()
            if left <= 0 or not select.select([self.sock], [], [], left)[0]:
                return None
            frame = self.sock.recv(4096)
            if len(frame) < F.ETH_HEADER or not frame[6] & 0x02:
                continue  # our own frame going out, or not from a slave
            try:
                _, datagrams = F.parse(frame)
            except F.FrameError:
                continue
            d = datagrams[0]
            if len(datagrams) == 1 and d.index == sent.index and d.cmd == sent.cmd and d.ado == sent.ado \
                    and len(d.data) == len(sent.data):
                return d  # anything else is a late answer to an earlier datagram


class Reader:
    """Reads of one kind of register with the checks that make them believable."""

    def __init__(self, port: RawPort, deadline: float) -> None:
        self.port, self.deadline = port, deadline

    def _one(self, cmd: int, adp: int, address: int, data: bytes):
        """A datagram that one slave must answer, sent again (up to WKC_TRIES times) while its
        working counter says otherwise: a counter corrupted on the wire is a transmission
        error, a counter that stays wrong is the bus (two slaves with one address, none)."""
        for _ in range(WKC_TRIES):
            d = self.port.exchange(cmd, adp, address, data, self.deadline)
            if d.wkc == 1:
                break
        return d

    def count(self) -> int:
        """How many slaves answer a broadcast; no frame back for a second means none is there
        (on a lossy link a frame comes back long before)."""
        try:
            d = self.port.exchange(F.BRD, 0, R.TYPE, bytes(2), min(self.deadline, time.monotonic() + SILENCE_S))
        except Unsettled:
            if time.monotonic() >= self.deadline:
                raise
            d = None
        if d is None or d.wkc == 0:
            raise NoAnswer("no slave answers (is anything plugged into the master port?)")
        return d.wkc

    def assign(self, position: int) -> None:
        """Give the slave at `position` its station address, and check that it took it."""
        adp = (1 - position) & 0xFFFF
        address = struct.pack("<H", NODE_OFFSET + position)
        if self._one(F.APWR, adp, R.STATION_ADDRESS, address).wkc != 1:
            raise Unsettled(f"slave {position}: no slave at that ring position took a station address")
        back = self._one(F.APRD, adp, R.STATION_ADDRESS, bytes(2))
        if back.wkc != 1 or bytes(back.data) != address:
            raise Unsettled(f"slave {position}: station address read back as 0x{bytes(back.data).hex()}")

    def register(self, position: int, address: int, length: int) -> bytes:
        """Read a register of every slave (sent until the answer comes back)."""
        d = self._one(F.FPRD, NODE_OFFSET + position, address, bytes(length))
        if d.wkc != 1:
            raise Unsettled(f"slave {position}: register 0x{address:04X} answered by {d.wkc} slaves")
        return bytes(d.data)

    def write(self, position: int, address: int, data: bytes) -> None:
        """Write a register of every slave."""
        d = self._one(F.FPWR, NODE_OFFSET + position, address, data)
        if d.wkc != 1:
            raise Unsettled(f"slave {position}: register 0x{address:04X} written by {d.wkc} slaves")

    def sii(self, position: int, word: int) -> int:
        """Two SII words through the EEPROM interface: address and read command, wait while
        busy, then the data (a command whose answer was lost is simply sent again)."""
        self._eeprom_idle(position)
        self.write(position, R.EEPROM_CONTROL, struct.pack("<HI", R.EEPROM_CMD_READ, word))
        status = self._eeprom_idle(position)
        if status & R.EEPROM_ERRORS:
            raise Unsettled(f"slave {position}: EEPROM error 0x{status:04X} reading word 0x{word:02X}")
        return struct.unpack("<I", self.register(position, R.EEPROM_DATA, 4))[0]

    def _eeprom_idle(self, position: int) -> int:
        """The EEPROM status once it is not busy (an EEPROM takes some 100 µs per read)."""
        for _ in range(100):
            status = struct.unpack("<H", self.register(position, R.EEPROM_CONTROL, 2))[0]
            if not status & R.EEPROM_BUSY:
                return status
        raise Unsettled(f"slave {position}: EEPROM busy")


def read_once(port: RawPort, deadline: float) -> BusSnapshot:
    """One complete reading of every slave; raises Unsettled if it cannot be believed."""
    reader = Reader(port, deadline)
    n = reader.count()
    slaves = []
    for pos in range(1, n + 1):
        reader.assign(pos)
    for pos in range(1, n + 1):
        dl = struct.unpack("<H", reader.register(pos, R.DL_STATUS, 2))[0]
        descriptor = reader.register(pos, R.PORT_DESCRIPTOR, 1)[0]
        vendor, product, revision, serial = (reader.sii(pos, w) for w in (
            R.SII_VENDOR_ID, R.SII_PRODUCT_CODE, R.SII_REVISION, R.SII_SERIAL))
        slaves.append(SlaveRecord(position=pos, dl_status=dl, port_descriptor=descriptor, vendor_id=vendor,
                                  product_code=product, revision=revision, serial=serial))
    if reader.count() != n:
        raise Unsettled("the number of slaves changed during the reading")
    try:
        return BusSnapshot(slaves=tuple(slaves))
    except ValueError as e:  # two units with one serial, ...
        raise Unsettled(e.errors()[0]["msg"] if hasattr(e, "errors") else str(e)) from None
