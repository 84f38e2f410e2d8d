"""Distributed clocks on the master's side: the sync modes a slave offers and takes
(ETG.1020's sync manager parameter objects, `bus.standard.sync`), the system-time difference an
ESC reports, and the phase lock that keeps the master's frames at a fixed point of the
SYNC0 cycle. Pure: reading and writing go through the callables it is given."""

from __future__ import annotations

from typing import Callable

from ..standard.objects import ObjectError
from ..standard.registers import PROCESSING_ORDER
from ..standard.sync import (DC_SYNC0, FREE_RUN, MIN_CYCLE_TIME, SM_INPUT_PARAMETER, SM_OUTPUT_PARAMETER,
                             SUPPORTS_SYNC0, SYNC_MODE, SYNC_MODES_SUPPORTED)

Read = Callable[[int, int], bytes]
Write = Callable[[int, int, bytes], None]


#: the master sends this long after SYNC0 (SOEM's examples' choice): the outputs are in the
#: drives well before the next pulse, which applies them
SHIFT_NS = 50_000


def supports_sync0(read: Read) -> bool:
    """Whether a slave's sync manager parameters offer DC SYNC0 (False: it has none)."""
    try:
        return bool(int.from_bytes(read(SM_OUTPUT_PARAMETER, SYNC_MODES_SUPPORTED)[:2], "little") & SUPPORTS_SYNC0)
    except ObjectError:
        return False


def select_sync0(read: Read, write: Write, cycle_ns: int) -> None:
    """In PRE-OP: both sync managers synchronous with SYNC0 at `cycle_ns`. Raises
    ValueError when the cycle is shorter than the slave's minimum, ObjectError on an abort."""
    minimum = int.from_bytes(read(SM_OUTPUT_PARAMETER, MIN_CYCLE_TIME)[:4], "little")
    if cycle_ns < minimum:
        raise ValueError(f"its shortest cycle is {minimum / 1e3:g} µs (0x1C32:05), the loop's is {cycle_ns / 1e3:g} µs")
    for index in (SM_OUTPUT_PARAMETER, SM_INPUT_PARAMETER):
        write(index, SYNC_MODE, DC_SYNC0.to_bytes(2, "little"))


def select_free_run(write: Write) -> None:
    """In PRE-OP: both sync managers free running (the outputs taken as they come)."""
    for index in (SM_OUTPUT_PARAMETER, SM_INPUT_PARAMETER):
        write(index, SYNC_MODE, FREE_RUN.to_bytes(2, "little"))


def propagation_delays(reference: int, parents: dict[int, tuple[int, int]], open_ports: dict[int, tuple[int, ...]],
                       times: dict[int, tuple[int, int, int, int]]) -> dict[int, int]:
    """Each DC slave's system time delay (0x0928, ns): how long the frame takes from the
    reference clock to it, from the port receive times one frame latched (0x0900..0x090C,
    `times`, 32-bit) and the tree (`parents`: position -> (parent, parent port); `open_ports`).

    A slave on its parent's port k: the frame leaves the parent when it is done with the
    open port before k in processing order (0, 3, 1, 2) and comes back on k; of that wait,
    the child's own subtree took (its last open port − its port 0), and the rest is the link
    twice. Its delay: the parent's, the parent's time before it sent the frame on, and one
    link. Slaves not under the reference through slaves with times are left out: their
    delays cannot be measured."""
    def since(t: int, t0: int) -> int:
        return (t - t0) % (1 << 32)

    def before(ports: tuple[int, ...], k: int) -> int:
        order = [p for p in (0, *PROCESSING_ORDER) if p in ports or p == 0]
        return order[order.index(k) - 1]

    def inside(position: int) -> int:  # from port 0 to the last open port in processing order
        ports = [p for p in (0, *PROCESSING_ORDER) if p in open_ports[position] or p == 0]
        return since(times[position][ports[-1]], times[position][0])

    delays = {reference: 0}
    for position in sorted(parents):  # ring order: a parent before its children
        parent, k = parents[position]
        if parent not in delays or position not in times:
            continue
        t = times[parent]
        sent = since(t[before(open_ports[parent], k)], t[0])
        link = (since(t[k], t[before(open_ports[parent], k)]) - inside(position)) // 2
        delays[position] = delays[parent] + sent + link
    return delays


def difference_ns(raw: int) -> int:
    """Register 0x092C: the ESC's system time minus the reference's (bit 31 the sign)."""
    return -(raw & 0x7FFFFFFF) if raw & 0x80000000 else raw & 0x7FFFFFFF


class PhaseLock:
    """The master's cycle kept at SHIFT_NS after SYNC0: the PI of SOEM's examples on the
    reference clock's system time as each frame brought it back. `update` gives the seconds
    to add to the next cycle's start."""

    def __init__(self, cycle_ns: int, shift_ns: int = SHIFT_NS) -> None:
        self.cycle, self.shift = cycle_ns, shift_ns
        self.integral = 0
        self.error_ns = 0  # the last frame's phase error

    def update(self, reference_ns: int) -> float:
        """The reference clock's time as this cycle's frame passed it; the correction (s)."""
        delta = (reference_ns - self.shift) % self.cycle
        if delta > self.cycle // 2:
            delta -= self.cycle
        self.integral += (delta > 0) - (delta < 0)
        self.error_ns = delta
        return (-(delta / 100) - (self.integral / 20)) * 1e-9
