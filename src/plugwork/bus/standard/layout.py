"""plugwork's own process-data layout: what a joint module of plugwork's dialect exchanges
with the master every cycle, and what a tool does. The master (bus.soem) and the modelled
slaves (bus.esc) both read it here; neither reaches into the other for it."""

import struct

#: process image of a drive, (name, CoE object, data type, bits): outputs (master -> slave)
#: and inputs. REAL is an IEEE float; the controlword's halt bit asks the drive to hold.
REAL, UINT16 = 0x0008, 0x0006
OUTPUTS = (("torque_reference", 0x6071, REAL, 32), ("controlword", 0x6040, UINT16, 16))
INPUTS = (("position", 0x6064, REAL, 32), ("velocity", 0x606C, REAL, 32), ("torque", 0x6077, REAL, 32))
OUTPUT_FORMAT, INPUT_FORMAT = "<fH", "<fff"
CONTROLWORD_HALT = 0x0100  # CiA 402 controlword bit 8

#: a 1-bit entry (a digital output or input) and its padding to a whole byte (ETG.1000.6: an
#: entry of index 0 is a gap)
BOOL, BYTE = 0x0001, 8


def tool_entries(actuation) -> tuple[tuple, tuple]:
    """The process image of a tool of plugwork's dialect (an end effector whose catalog entry
    has `actuation`), as (name, object, data type, bits, subindex): its output entry, then
    its input entry (if any), each a REAL or one bit padded to a byte."""
    def entries(name, entry):
        if entry is None:
            return ()
        if entry.bits == 1:
            return ((name, entry.object, BOOL, 1, entry.subindex), ("gap", 0, 0, BYTE - 1, 0))
        return ((name, entry.object, REAL, 32, entry.subindex),)
    return entries("command", actuation.output), entries("reading", actuation.input)


def entry_bytes(entries) -> int:
    """The bytes a process image of (name, object, data type, bits, ...) entries takes."""
    return sum(e[3] for e in entries) // 8


def tool_bytes(entry, width: float, stroke: float) -> bytes:
    """A width (m) as a tool's entry carries it: a REAL, or one bit (1: closed, below half its stroke)."""
    return struct.pack("<f", width) if entry.bits == 32 else bytes([width < stroke / 2])


def tool_width(entry, data: bytes, stroke: float) -> float:
    """The width (m) a tool's entry says: its REAL, or its bit (closed: 0, open: the stroke)."""
    return struct.unpack_from("<f", data)[0] if entry.bits == 32 else (0.0 if data[0] & 1 else stroke)
