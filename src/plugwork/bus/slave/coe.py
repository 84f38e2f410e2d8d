"""CoE (CANopen over EtherCAT, ETG.1000.6) in a slave: the SDO server behind its mailbox.

Written from the standard, not from plugwork's master: a request is a mailbox (6-byte
header: length, address, channel/priority, type | counter << 4), a CoE header (number,
service << 12) and an SDO frame (command, index, subindex, 4 data bytes, more data).
Upload and download, expedited, normal and segmented (the toggle bit checked); an error is
an abort frame with the abort code. A repeated mailbox counter is a retransmission: it is
not served twice.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from ..standard.objects import TOO_LONG, UNSUPPORTED_ACCESS, ObjectDictionary, ObjectError

MAILBOX_HEADER = struct.Struct("<HHBB")  # length, address, channel | priority << 6, type | counter << 4
MBX_ERROR, MBX_COE = 0x00, 0x03
COE_EMERGENCY, COE_SDO_REQUEST, COE_SDO_RESPONSE = 0x1, 0x2, 0x3
SDO_HEADER = struct.Struct("<BHB")  # command, index, subindex

# client command specifiers (bits 5-7 of the command byte)
CCS_DOWNLOAD_SEGMENT, CCS_DOWNLOAD, CCS_UPLOAD, CCS_UPLOAD_SEGMENT, CCS_ABORT = 0, 1, 2, 3, 4
COMPLETE_ACCESS = 0x10
TOGGLE = 0x10
ABORT_COMMAND = 0x80
TOGGLE_NOT_ALTERNATED, COMMAND_UNKNOWN = 0x05030000, 0x05040001


@dataclass
class _Transfer:
    """A segmented transfer under way: what is left to send, or what has come so far."""

    index: int
    sub: int
    upload: bool
    data: bytearray = field(default_factory=bytearray)
    size: int = 0
    toggle: int = 0


class SdoServer:
    """One slave's SDO server over its object dictionary, for mailboxes of `mailbox_size` bytes."""

    def __init__(self, objects: ObjectDictionary, mailbox_size: int, broken_complete_access: bool = False) -> None:
        """`broken_complete_access`: a device that advertises complete access and answers it
        with a response whose index and subindex are zero (a firmware fault masters meet)."""
        self.objects = objects
        self.mailbox_size = mailbox_size
        self.broken_complete_access = broken_complete_access
        self.last_counter = 0
        self._sent = 0  # this slave's own mailbox counter, 1..7
        self._transfer: _Transfer | None = None

    def handle(self, mailbox: bytes) -> bytes | None:
        """The response mailbox to a request mailbox (None: nothing to answer, e.g. a repeat)."""
        length, address, channel, kind = MAILBOX_HEADER.unpack_from(mailbox)
        counter = (kind >> 4) & 0x07
        if counter and counter == self.last_counter:
            return None  # the master sent this one again: it was served already
        self.last_counter = counter
        if kind & 0x0F != MBX_COE:
            return self._mailbox_error(0x0002)  # unsupported protocol
        body = mailbox[MAILBOX_HEADER.size : MAILBOX_HEADER.size + length]
        if len(body) < 2 + SDO_HEADER.size or struct.unpack_from("<H", body)[0] >> 12 != COE_SDO_REQUEST:
            return self._mailbox_error(0x0003)  # invalid header (or an unsupported CoE service)
        sdo = body[2:]
        command, index, sub = SDO_HEADER.unpack_from(sdo)
        if command >> 5 == CCS_ABORT:  # the master gives up a transfer: nothing to answer
            self._transfer = None
            return None
        try:
            reply, service = self._sdo(command, index, sub, sdo), COE_SDO_RESPONSE
        except ObjectError as e:  # an abort is an "Abort SDO Transfer Request" (service 2), whoever sends it
            self._transfer = None
            reply, service = struct.pack("<BHBI", ABORT_COMMAND, index, sub, e.code), COE_SDO_REQUEST
        return self._mailbox(struct.pack("<H", service << 12) + reply)

    # the SDO services ---------------------------------------------------------------------
    def _sdo(self, command: int, index: int, sub: int, sdo: bytes) -> bytes:
        ccs = command >> 5
        if ccs in (CCS_UPLOAD, CCS_DOWNLOAD) and command & COMPLETE_ACCESS:
            if self.broken_complete_access and ccs == CCS_UPLOAD:
                return struct.pack("<BHB", 0x4F, 0, 0) + self.objects.read(index, 0)[:1].ljust(4, b"\0")
            raise ObjectError(UNSUPPORTED_ACCESS)  # this server does not advertise complete access
        if ccs == CCS_UPLOAD:
            return self._upload(index, sub)
        if ccs == CCS_UPLOAD_SEGMENT:
            return self._upload_segment(command, sdo)
        if ccs == CCS_DOWNLOAD:
            return self._download(command, index, sub, sdo)
        if ccs == CCS_DOWNLOAD_SEGMENT:
            return self._download_segment(command, sdo)
        raise ObjectError(COMMAND_UNKNOWN)

    def _upload(self, index: int, sub: int) -> bytes:
        self._transfer = None
        data = self.objects.read(index, sub)
        if 1 <= len(data) <= 4:  # expedited: the data in the frame, its size (1-4) in the command
            return struct.pack("<BHB", 0x43 | ((4 - len(data)) << 2), index, sub) + data.ljust(4, b"\0")
        room = self.mailbox_size - MAILBOX_HEADER.size - 2 - SDO_HEADER.size - 4
        first, rest = data[:room], data[room:]
        if rest:
            self._transfer = _Transfer(index, sub, True, bytearray(rest))
        return struct.pack("<BHBI", 0x41, index, sub, len(data)) + first  # normal: size indicated

    def _upload_segment(self, command: int, sdo: bytes) -> bytes:
        t = self._transfer
        if t is None or not t.upload:
            raise ObjectError(COMMAND_UNKNOWN)
        toggle = command & TOGGLE
        if toggle != t.toggle:
            self._transfer = None
            raise ObjectError(TOGGLE_NOT_ALTERNATED)
        room = self.mailbox_size - MAILBOX_HEADER.size - 2 - 1
        chunk, t.data = bytes(t.data[:room]), t.data[room:]
        last = not t.data
        t.toggle ^= TOGGLE
        if last:
            self._transfer = None
        unused = max(0, 7 - len(chunk))
        return bytes([toggle | (unused << 1) | int(last)]) + chunk.ljust(7, b"\0")

    def _download(self, command: int, index: int, sub: int, sdo: bytes) -> bytes:
        self._transfer = None
        if command & 0x02:  # expedited: the size in the command (when indicated)
            n = 4 - ((command >> 2) & 0x03) if command & 0x01 else 4
            self.objects.write(index, sub, sdo[4 : 4 + n])
        else:
            size = struct.unpack_from("<I", sdo, 4)[0]
            data = sdo[8:]
            if len(data) >= size:
                self.objects.write(index, sub, data[:size])
            else:  # segments follow: refuse now what can be refused, store at the end
                if size > self.objects.writable(index, sub).max_length:
                    raise ObjectError(TOO_LONG)
                self._transfer = _Transfer(index, sub, False, bytearray(data), size)
        return struct.pack("<BHBI", 0x60, index, sub, 0)

    def _download_segment(self, command: int, sdo: bytes) -> bytes:
        t = self._transfer
        if t is None or t.upload:
            raise ObjectError(COMMAND_UNKNOWN)
        toggle = command & TOGGLE
        if toggle != t.toggle:
            self._transfer = None
            raise ObjectError(TOGGLE_NOT_ALTERNATED)
        t.toggle ^= TOGGLE
        data = sdo[1:]
        if command & 0x01:  # the last segment: padded to 7 bytes, the padding said in the command
            if len(data) == 7:
                data = data[: 7 - ((command >> 1) & 0x07)]
            t.data += data
            self._transfer = None
            self.objects.write(t.index, t.sub, bytes(t.data[: t.size]))
        else:
            t.data += data
        return bytes([0x20 | toggle]) + bytes(7)

    def emergency(self, code: int, register: int, data: bytes = b"") -> bytes:
        """An emergency mailbox (CoE service 1): error code, error register (0x1001), and five
        bytes of manufacturer-specific data."""
        body = struct.pack("<HHB5s", COE_EMERGENCY << 12, code, register, bytes(data)[:5])
        return self._mailbox(body)

    # mailbox frames -------------------------------------------------------------------------
    def _mailbox(self, body: bytes) -> bytes:
        self._sent = self._sent % 7 + 1
        return MAILBOX_HEADER.pack(len(body), 0, 0, MBX_COE | self._sent << 4) + body

    def _mailbox_error(self, detail: int) -> bytes:
        return MAILBOX_HEADER.pack(4, 0, 0, MBX_ERROR) + struct.pack("<HH", 0x0001, detail)
