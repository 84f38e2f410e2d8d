"""An emulated ESC's distributed clock (ETG.1000.4 §6.8 and the ESC datasheets), as the
silicon behaves, for any master to configure.

- **A local clock** in ns that starts at its own moment and runs a few ppm off (a crystal).
- **Receive times**, latched by a write to 0x0900, when the frame reached each port and the
  processing unit. The ring says when (`wire_times`): a frame takes time through each ESC and
  cable, so the latched times are what a master measures propagation delays from.
- **System time** = local time + offset (0x0920). A write to 0x0910 (a master's ARMW/FRMW of
  the reference clock's time) is compared with the local copy plus the delay (0x0928); the
  difference goes to 0x092C and into the time control loop, which slews the clock (at most
  100 ppm) until it follows the reference.
- **SYNC0**: with cyclic operation and SYNC0 activated (0x0981), pulses at the start time
  (0x0990) and every cycle (0x09A0) after it; 0x0990 then reads the next pulse.
"""

from __future__ import annotations

import random
import struct

from ..standard import registers as R

MAX_RATE = 1e-4  # the control loop slews the clock by at most 100 ppm
GAIN = 50.0  # 1/s: the loop's proportional gain on the difference
INTEGRAL = GAIN**2 / 4  # 1/s²: critically damped, so the crystal's drift leaves no lasting difference
CRYSTAL_PPM = 20.0  # ±: how far a local clock runs off
U64 = 1 << 64

# the time a frame takes (ns): across an open link (the PHYs at both ends and the cable), the
# same both ways; from one port to the next inside an ESC (processing on the fly, or a closed
# port's loopback). Real ESCs differ by tens of ns between the two directions, and so do these.
LINK_NS, INTERNAL_NS = 250, 10


def wire_times(root) -> dict[int, tuple[int, int, int, int, int]]:
    """When a frame entering `root`'s port 0 at 0 ns reaches each ESC of the tree: the
    receive time of ports 0..3 (a frame returning from a child; a closed port: when the
    frame is looped back inside) and of its processing unit, by id() of the ESC."""
    out: dict[int, tuple[int, int, int, int, int]] = {}

    def visit(esc, t: int) -> int:
        ports, unit = [t, 0, 0, 0], t + INTERNAL_NS
        for port in R.PROCESSING_ORDER:
            t += INTERNAL_NS
            child = esc.links.get(port)
            if child is not None:
                t = visit(child, t + LINK_NS) + LINK_NS
            ports[port] = t
        out[id(esc)] = (*ports, unit)
        return t + INTERNAL_NS

    visit(root, 0)
    return out


class DcClock:
    """One ESC's DC unit over its register memory `mem`; `now` is the host time (ns) the
    frame passes the ESC at, set by the ring before each frame."""

    def __init__(self, mem: bytearray, seed: int, host_ns: int) -> None:
        rng = random.Random(seed)
        self.mem = mem
        self.drift = rng.uniform(-CRYSTAL_PPM, CRYSTAL_PPM) * 1e-6
        self._host, self._local = host_ns, rng.randrange(10**9)  # powered up at its own moment
        self._correction = self._integral = 0.0
        self._last_write: int | None = None
        self._start, self._started = 0, False  # SYNC0's start time, and whether it will be reached
        self.times: tuple[int, int, int, int, int] = (0, 0, 0, 0, 0)  # this frame's wire times
        self.now = host_ns

    # the clocks -----------------------------------------------------------------------------
    def local(self, host_ns: int) -> int:
        """The local time at a host time."""
        return self._local + round((host_ns - self._host) * (1.0 + self.drift + self._correction))

    def system(self, host_ns: int) -> int:
        """The system time at a host time: local + offset (64 bits)."""
        offset = struct.unpack_from("<Q", self.mem, R.DC_SYSTEM_TIME_OFFSET)[0]
        return (self.local(host_ns) + offset) % U64

    def set_drift(self, ppm: float, host_ns: int) -> None:
        """A crystal off by `ppm` from now on; beyond the loop's MAX_RATE the clock cannot lock."""
        self._rebase(host_ns)
        self.drift = ppm * 1e-6

    def _rebase(self, host_ns: int) -> None:
        self._local, self._host = self.local(host_ns), host_ns

    # what a datagram does ----------------------------------------------------------------------
    def refresh(self, address: int, length: int) -> None:
        """Before a read: the live registers (system time, the next SYNC0)."""
        end = address + length
        if address < R.DC_SYSTEM_TIME + 8 and end > R.DC_SYSTEM_TIME:
            struct.pack_into("<Q", self.mem, R.DC_SYSTEM_TIME, self.system(self.now + self.times[4]))
        if address < R.DC_START_TIME + 8 and end > R.DC_START_TIME and self.sync0_active:
            start, cycle = self._sync0()
            t = self.system(self.now)
            nxt = start if t < start else start + ((t - start) // cycle + 1) * cycle
            struct.pack_into("<Q", self.mem, R.DC_START_TIME, nxt % U64)

    def written(self, address: int, data: bytes) -> None:
        """After a write: latch receive times, compare a system time, take a start time."""
        end = address + len(data)
        if address <= R.DC_SYSTEM_TIME and end >= R.DC_SYSTEM_TIME + 4:  # reads give the live time again
            wide = end >= R.DC_SYSTEM_TIME + 8
            self._compare(int.from_bytes(self.mem[R.DC_SYSTEM_TIME:R.DC_SYSTEM_TIME + (8 if wide else 4)], "little"), wide)
            if address == R.DC_SYSTEM_TIME and end <= R.DC_SYSTEM_TIME + 8:
                return  # each process frame's FRMW: nothing else written
        if address <= R.DC_RECEIVE_TIME < end:
            t = self.now
            struct.pack_into("<4I", self.mem, R.DC_RECEIVE_TIME, *(self.local(t + d) & 0xFFFFFFFF for d in self.times[:4]))
            struct.pack_into("<Q", self.mem, R.DC_RECEIVE_TIME_PU, self.local(t + self.times[4]) % U64)
        if address <= R.DC_SYSTEM_TIME_OFFSET < end:
            self._last_write = None  # a new time base: the loop starts afresh
        if address <= R.DC_SPEED_COUNTER_START < end:  # the time control loop is reset
            self._rebase(self.now)
            self._correction = self._integral = 0.0
            self._last_write = None
            self.mem[R.DC_SYSTEM_TIME_DIFFERENCE:R.DC_SYSTEM_TIME_DIFFERENCE + 4] = bytes(4)
        if address < R.DC_START_TIME + 8 and end > R.DC_START_TIME:
            self._start = struct.unpack_from("<Q", self.mem, R.DC_START_TIME)[0]
        if address <= R.DC_ACTIVATION < end:
            # a start time already past is never reached (64-bit compare): SYNC0 does not start
            self._started = self.mem[R.DC_ACTIVATION] & 0x03 == 0x03 and self._start > self.system(self.now)

    def _compare(self, received: int, wide: bool) -> None:
        """The time control loop: the difference of the local copy from the received time plus
        the delay, filtered into the clock's rate."""
        t = self.now + self.times[4]
        offset, delay = struct.unpack_from("<QI", self.mem, R.DC_SYSTEM_TIME_OFFSET)
        local = self.local(t)
        if wide:
            diff = (local + offset - received - delay + (1 << 63)) % U64 - (1 << 63)
        else:  # a 32-bit write compares the low 32 bits
            diff = (local + offset - received - delay + (1 << 31)) % (1 << 32) - (1 << 31)
        struct.pack_into("<I", self.mem, R.DC_SYSTEM_TIME_DIFFERENCE, min(abs(diff), 0x7FFFFFFF) | (0x80000000 if diff < 0 else 0))
        dt = 0.0 if self._last_write is None else min((t - self._last_write) * 1e-9, 0.1)
        self._last_write, self._local, self._host = t, local, t
        error = diff * 1e-9
        self._integral = min(MAX_RATE, max(-MAX_RATE, self._integral - INTEGRAL * error * dt))
        self._correction = min(MAX_RATE, max(-MAX_RATE, self._integral - GAIN * error))

    # SYNC0 ----------------------------------------------------------------------------------------
    def _sync0(self) -> tuple[int, int]:
        return self._start, struct.unpack_from("<I", self.mem, R.DC_SYNC0_CYCLE)[0]

    @property
    def sync0_active(self) -> bool:
        """Cyclic operation and SYNC0 activated, with a cycle time and a start time it will reach."""
        return self._started and self.mem[R.DC_ACTIVATION] & 0x03 == 0x03 and self._sync0()[1] > 0

    @property
    def sync0_cycle_ns(self) -> int:
        """The SYNC0 cycle (0: not active)."""
        return self._sync0()[1] if self.sync0_active else 0
