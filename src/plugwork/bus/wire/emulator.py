"""EtherCAT datagram processing over a ring of ESC models: what the slaves do to a frame.

Every datagram of a frame visits the slaves in ring order with the real addressing rules
(auto-increment, configured station address, broadcast, logical through FMMUs) and the
real working-counter rules; the master gets the frame back with the data and counters
the slaves left in it. The same ESC model serves the in-process virtual bus.
"""

from __future__ import annotations

import random
import struct
import time
from dataclasses import dataclass, field

from . import frames as F
from ..standard import registers as R
from ..slave.dc_clock import wire_times
from ..slave.esc import Esc


@dataclass
class Faults:
    """What the emulator does wrong on purpose: dropped, late and corrupted frames."""

    drop: float = 0.0  # fraction of frames never answered
    delay: float = 0.0  # fraction of frames answered late
    delay_ms: float = 5.0  # by this much
    bad_wkc: float = 0.0  # fraction of frames with one working counter off by one
    stuck: set[int] = field(default_factory=set)  # ring positions that never reach OP
    seed: int = 0
    no_dc: bool = False  # ESCs without distributed clocks (register 0x0008 says so)

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)


class EmulatedRing:
    """The ESC models of a ring answering datagrams as hardware would."""

    def __init__(self, ring: list[Esc], faults: Faults | None = None) -> None:
        self.faults = faults or Faults()
        self.set_ring(ring)
        self.frames = 0
        self.dropped = 0
        self.process_frames = 0  # answered frames that carried process data (LRD/LWR/LRW)

    def set_ring(self, ring: list[Esc]) -> None:
        """Replace the ring (a module plugged or unplugged)."""
        self.ring = ring
        for pos, esc in enumerate(ring, start=1):
            esc.refuse_op = pos in self.faults.stuck
            if self.faults.no_dc:
                esc.mem[R.FEATURES] &= ~R.DC_SUPPORTED & 0xFF
        wire = wire_times(ring[0]) if ring else {}
        for esc in ring:
            esc.clock.times = wire[id(esc)]

    def clocks(self) -> list[dict]:
        """Each DC slave's system time against the reference's (the first slave's) at one
        instant, as no master can measure it, and its SYNC0 cycle (0: not running)."""
        if self.faults.no_dc or not self.ring:
            return []
        now = time.monotonic_ns()
        reference = self.ring[0].clock.system(now)
        return [{"position": pos, "label": esc.label, "sync0_cycle_ns": esc.clock.sync0_cycle_ns,
                 "difference_ns": (esc.clock.system(now) - reference + (1 << 63)) % (1 << 64) - (1 << 63)}
                for pos, esc in enumerate(self.ring, start=1)]

    def handle(self, frame: bytes) -> bytes | None:
        """The frame as it comes back to the master, or None when it is lost."""
        self.frames += 1
        try:
            header, datagrams = F.parse(frame)
        except F.FrameError:
            return None
        if self.faults.drop and self.faults.rng.random() < self.faults.drop:
            self.dropped += 1
            return None
        if self.faults.delay and self.faults.rng.random() < self.faults.delay:
            time.sleep(self.faults.delay_ms / 1000)
        now = time.monotonic_ns()  # when the frame reached the first ESC: the clocks' wire time
        for esc in self.ring:
            esc.clock.now = now
        for d in datagrams:
            self.datagram(d)
        if any(d.cmd in (F.LRD, F.LWR, F.LRW) for d in datagrams):
            self.process_frames += 1
        if self.faults.bad_wkc and datagrams and self.faults.rng.random() < self.faults.bad_wkc:
            # the process data's counter where the frame has process data (beside it may ride a DC datagram)
            process = [d for d in datagrams if d.cmd in (F.LRD, F.LWR, F.LRW)]
            (process[0] if process else datagrams[self.faults.rng.randrange(len(datagrams))]).wkc += 1
        # the first ESC marks the source MAC as locally administered, as real ESCs do
        header = header[:6] + bytes([header[6] | 0x02]) + header[7:]
        return F.build(header, datagrams)

    def datagram(self, d: F.Datagram) -> None:
        """Process one datagram through the ring, in order."""
        cmd, n = d.cmd, len(d.data)
        ado = d.ado
        if cmd in (F.APRD, F.APWR, F.APRW, F.ARMW):
            adp = d.adp
            for esc in self.ring:
                if adp == 0:
                    d.wkc += self._access(esc, cmd, ado, d.data)
                elif cmd == F.ARMW:
                    esc.write(ado, bytes(d.data))
                    d.wkc += 1
                adp = (adp + 1) & 0xFFFF
            d.address = (ado << 16) | adp
        elif cmd in (F.FPRD, F.FPWR, F.FPRW, F.FRMW):
            for esc in self.ring:
                if struct.unpack_from("<H", esc.mem, R.STATION_ADDRESS)[0] == d.adp:
                    d.wkc += self._access(esc, cmd, ado, d.data)
                elif cmd == F.FRMW:
                    esc.write(ado, bytes(d.data))
                    d.wkc += 1
        elif cmd in (F.BRD, F.BWR, F.BRW):
            adp = d.adp
            for esc in self.ring:
                if cmd == F.BRD:
                    d.data[:] = bytes(a | b for a, b in zip(d.data, esc.read(ado, n)))
                    d.wkc += 1
                else:
                    d.wkc += self._access(esc, cmd, ado, d.data)
                adp = (adp + 1) & 0xFFFF
            d.address = (ado << 16) | adp
        elif cmd in (F.LRD, F.LWR, F.LRW):
            for esc in self.ring:
                d.wkc += esc.logical(cmd, d.address, d.data)

    @staticmethod
    def _access(esc: Esc, cmd: int, ado: int, data: bytearray) -> int:
        if ado + len(data) > R.REGISTER_SPACE:
            return 0  # no such memory: the slave does not count the datagram
        if not esc.serves(ado, len(data), cmd not in (F.APRD, F.FPRD, F.ARMW, F.FRMW)):
            return 0  # a full write mailbox, an empty read mailbox: not taken
        if cmd in (F.APRD, F.FPRD, F.ARMW, F.FRMW):
            data[:] = esc.read(ado, len(data))
            return 1
        if cmd in (F.APWR, F.FPWR, F.BWR):
            esc.write(ado, bytes(data))
            return 1
        # read-write: the frame takes the old value, the slave the new one
        new = bytes(data)
        data[:] = esc.read(ado, len(data))
        esc.write(ado, new)
        return 3
