"""EtherCAT frames on Ethernet (EtherType 0x88A4): parse and rebuild, datagram by datagram."""

from __future__ import annotations

import struct
from dataclasses import dataclass

ETHERTYPE = 0x88A4
ETH_HEADER = 14

# datagram commands
NOP, APRD, APWR, APRW, FPRD, FPWR, FPRW, BRD, BWR, BRW, LRD, LWR, LRW, ARMW, FRMW = range(15)
NAMES = {NOP: "NOP", APRD: "APRD", APWR: "APWR", APRW: "APRW", FPRD: "FPRD", FPWR: "FPWR", FPRW: "FPRW",
         BRD: "BRD", BWR: "BWR", BRW: "BRW", LRD: "LRD", LWR: "LWR", LRW: "LRW", ARMW: "ARMW", FRMW: "FRMW"}


class FrameError(ValueError):
    """Not a well-formed EtherCAT frame."""


@dataclass
class Datagram:
    """One EtherCAT datagram: command, address, data and working counter."""

    cmd: int
    index: int
    address: int  # 32 bits: ADP (low 16) + ADO (high 16), or a logical address
    data: bytearray
    wkc: int
    irq: int = 0
    flags: int = 0  # the circulating bit and the reserved bits of the length word

    @property
    def adp(self) -> int:
        """The position or station part of the address."""
        return self.address & 0xFFFF

    @property
    def ado(self) -> int:
        """The register offset part of the address."""
        return self.address >> 16


def parse(frame: bytes) -> tuple[bytes, list[Datagram]]:
    """(Ethernet header, datagrams) of a frame; raises FrameError."""
    if len(frame) < ETH_HEADER + 2 or struct.unpack_from(">H", frame, 12)[0] != ETHERTYPE:
        raise FrameError("not an EtherCAT frame")
    head = struct.unpack_from("<H", frame, ETH_HEADER)[0]
    length, kind = head & 0x07FF, head >> 12
    if kind != 1 or ETH_HEADER + 2 + length > len(frame):
        raise FrameError(f"EtherCAT header type {kind}, length {length}: not a datagram frame")
    datagrams = []
    pos, end = ETH_HEADER + 2, ETH_HEADER + 2 + length
    while True:
        if pos + 12 > end:
            raise FrameError("datagram header runs past the frame")
        cmd, idx, address, lenword, irq = struct.unpack_from("<BBIHH", frame, pos)
        n = lenword & 0x07FF
        if pos + 10 + n + 2 > end:
            raise FrameError("datagram data runs past the frame")
        data = bytearray(frame[pos + 10 : pos + 10 + n])
        wkc = struct.unpack_from("<H", frame, pos + 10 + n)[0]
        datagrams.append(Datagram(cmd, idx, address, data, wkc, irq, lenword & 0x7800 | lenword & 0x4000))
        pos += 12 + n
        if not lenword & 0x8000:
            return bytes(frame[:ETH_HEADER]), datagrams


def build(header: bytes, datagrams: list[Datagram], minimum: int = 60) -> bytes:
    """An EtherCAT frame of datagrams."""
    body = bytearray()
    for i, d in enumerate(datagrams):
        more = 0x8000 if i < len(datagrams) - 1 else 0
        body += struct.pack("<BBIHH", d.cmd, d.index, d.address & 0xFFFFFFFF, len(d.data) | d.flags | more, d.irq)
        body += d.data
        body += struct.pack("<H", d.wkc & 0xFFFF)
    frame = bytearray(header) + struct.pack("<H", len(body) | 0x1000) + body
    if len(frame) < minimum:
        frame += bytes(minimum - len(frame))
    return bytes(frame)
