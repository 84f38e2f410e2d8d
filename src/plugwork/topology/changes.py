"""What changed between two readings of the bus, in words a person acts on: which link went
down or came up, at which slave and port, and how many slaves it took or brought."""

from __future__ import annotations

from typing import Callable

from ..bus.snapshot import BusSnapshot, SlaveRecord
from .reconstruct import NetworkTree, reconstruct


def _keys(tree: NetworkTree) -> list[tuple]:
    """A key per slave that survives a change elsewhere: its unit serial and product, and
    which of that unit's ESCs it is."""
    seen: dict[tuple, int] = {}
    keys = []
    for n in tree.nodes:
        base = (n.slave.serial, n.slave.product_code)
        seen[base] = seen.get(base, -1) + 1
        keys.append((*base, seen[base]))
    return keys


def describe_change(before: BusSnapshot | None, after: BusSnapshot,
                    name: Callable[[SlaveRecord], str] = lambda s: "",
                    trees: tuple[NetworkTree | None, NetworkTree | None] = (None, None)) -> str:
    """E.g. 'slave 3 (joint_elbow_l, serial 1003) port 1: link down, 5 slaves gone'.
    `name` gives a slave's module name where the caller knows it; `trees`, the snapshots'
    reconstructions where the caller has them (half a millisecond each at 100 slaves)."""
    if before is None:
        return f"{len(after.slaves)} slaves found"
    try:
        old = trees[0] if trees[0] is not None else reconstruct(before)
        new = trees[1] if trees[1] is not None else reconstruct(after)
    except Exception:  # a snapshot that is not a tree is reported where it is modelled
        return f"the bus changed ({len(before.slaves)} -> {len(after.slaves)} slaves)"
    old_keys, new_keys = _keys(old), _keys(new)
    lines = []
    for tree, keys, others, verb in ((old, old_keys, set(new_keys), "link down, {} gone"),
                                      (new, new_keys, set(old_keys), "link up, {} more")):
        index = {n.position: k for n, k in zip(tree.nodes, keys)}
        gone = {n.position for n, k in zip(tree.nodes, keys) if k not in others}
        for pos in sorted(gone):
            node = tree.node(pos)
            if node.parent in gone:
                continue  # behind a link already named
            count = sum(1 for p in gone if _under(tree, p, pos))
            what = verb.format(f"{count} slave{'s' if count != 1 else ''}")
            if node.parent == 0:
                lines.append(f"master port: {what}")
                continue
            parent = tree.node(node.parent)
            label = ", ".join(x for x in (name(parent.slave), f"serial {index[node.parent][0]}") if x)
            lines.append(f"slave {node.parent} ({label}) port {node.parent_port}: {what}")
    return "; ".join(lines) or "the same slaves, changed registers"


def _under(tree: NetworkTree, position: int, root: int) -> bool:
    while position:
        if position == root:
            return True
        position = tree.node(position).parent
    return False
