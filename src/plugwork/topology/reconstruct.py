"""Parent and parent port of every slave, from ring order and open ports alone.

An ESC passes a frame through port 0 -> processing unit -> 3 -> 1 -> 2 -> 0, skipping
closed ports, so the ring is the pre-order walk of the tree with children taken in port
order 3, 1, 2. Walking the ring with a stack of "open ports still waiting for a child"
undoes that walk; any inconsistency is reported rather than guessed around.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from ..bus.standard.registers import PROCESSING_ORDER
from ..bus.snapshot import BusSnapshot, SlaveRecord
from ..errors import TopologyError


@dataclass(frozen=True)
class NetworkNode:
    """One slave of χ: its position, parent, parent port and open ports."""

    position: int
    parent: int  # 0 = the master
    parent_port: int | None  # None under the master
    open_ports: tuple[int, ...]
    slave: SlaveRecord


@dataclass(frozen=True)
class NetworkTree:
    """χ: slaves as nodes, (parent, port) as edges; nodes in ring order."""

    nodes: tuple[NetworkNode, ...]

    def node(self, position: int) -> NetworkNode:
        """The node at ring position `position`."""
        return self.nodes[position - 1]

    def children(self, position: int) -> list[NetworkNode]:
        """Positions of the slaves behind `position`."""
        return [n for n in self.nodes if n.parent == position]

    def edges(self) -> list[tuple[int, int, int | None]]:
        """(position, parent, parent port) of every slave."""
        return [(n.position, n.parent, n.parent_port) for n in self.nodes]


@lru_cache(maxsize=2)
def reconstruct(snapshot: BusSnapshot) -> NetworkTree:
    """χ from a snapshot by the stack walk of the ring order; errors say which slave and port do not fit.

    The snapshot is immutable and so is χ: the one built a moment ago is handed over again
    (the SOEM scan checks every reading with it, then the runtime models the reading it
    returned), at the price of a hash (3 µs for 8 slaves, a tenth of the walk)."""
    if not snapshot.slaves:
        raise TopologyError("the bus snapshot has no slaves: nothing answers on the ring")
    nodes: list[NetworkNode] = []
    stack: list[tuple[int, list[int]]] = []
    for slave in snapshot.slaves:
        pos = slave.position
        ports = slave.ports_open
        implemented = slave.ports_implemented
        ghost = [p for p in ports if p not in implemented]
        if ghost:
            raise TopologyError(
                f"slave {pos}: port(s) {ghost} open but not implemented (port descriptor 0x{slave.port_descriptor:02X})"
            )
        if 0 not in ports:
            raise TopologyError(
                f"slave {pos}: port 0 is not open; port 0 must face the master (reversed cable or unsupported wiring)"
            )
        if not nodes:
            parent, parent_port = 0, None
        else:
            while stack and not stack[-1][1]:
                stack.pop()
            if not stack:
                raise TopologyError(
                    f"slave {pos}: more slaves than open ports; no slave before it has an open port left for it"
                )
            parent, queue = stack[-1]
            parent_port = queue.pop(0)
        nodes.append(NetworkNode(pos, parent, parent_port, ports, slave))
        stack.append((pos, [p for p in PROCESSING_ORDER if p in ports]))
    dangling = [(pos, queue) for pos, queue in stack if queue]
    if dangling:
        where = "; ".join(f"slave {pos} port(s) {queue}" for pos, queue in dangling)
        raise TopologyError(f"open port with nothing behind it: {where}")
    return NetworkTree(nodes=tuple(nodes))
