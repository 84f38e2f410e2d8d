"""χ in the compact form the paper uses (Sec. III-B): Chen's assembly incidence matrix (AIM),
with every slave a vertex, joints and links alike.

One row per slave in ring order, one column per connection between two slaves (named by
the slave behind it, in ring order); an entry is the port of the row's ESC on that
connection, None where that slave is not on it. Chen numbers ports from 1 and writes 0 for
none; here the entries are the ESCs' own port numbers (0-3), port 0 being the upstream one.
The first slave's link to the master is no column (the master is no vertex of χ).
"""

from __future__ import annotations

from dataclasses import dataclass

from .reconstruct import NetworkTree

UPSTREAM_PORT = 0  # the port a slave's parent is on (reconstruct's convention, from the ESC's frame path)


@dataclass(frozen=True)
class IncidenceMatrix:
    """χ's AIM: `ports[r][c]` is the port of slave `rows[r]` on connection `columns[c]` (parent, child)."""

    rows: tuple[int, ...]
    columns: tuple[tuple[int, int], ...]
    ports: tuple[tuple[int | None, ...], ...]

    def as_json(self) -> dict:
        """rows, columns ([parent, child]) and ports (null: not on it), as the API gives them."""
        return {"rows": list(self.rows), "columns": [list(c) for c in self.columns], "ports": [list(r) for r in self.ports]}

    def text(self, types: dict[int, str] | None = None) -> str:
        """The matrix for a person: a column per connection (parent→child), a row per slave
        with its type when given, · where a slave is not on a connection."""
        heads = [f"{p}→{c}" for p, c in self.columns]
        width = max([4, *map(len, heads)])
        digits = len(str(max(self.rows)))
        label = {r: f"slave {r:>{digits}}" + (f" {types[r]}" if types and r in types else "") for r in self.rows}
        left = max(len(v) for v in label.values())
        lines = [" " * left + "".join(h.rjust(width + 1) for h in heads)]
        for r, row in zip(self.rows, self.ports):
            lines.append(label[r].ljust(left) + "".join(("·" if p is None else str(p)).rjust(width + 1) for p in row))
        return "\n".join(lines)


def incidence_matrix(tree: NetworkTree) -> IncidenceMatrix:
    """The AIM of χ (a pure function of the tree)."""
    rows = tuple(n.position for n in tree.nodes)
    below = [n for n in tree.nodes if n.parent != 0]  # every slave but the first: one connection each
    index = {r: k for k, r in enumerate(rows)}
    ports = [[None] * len(below) for _ in rows]
    for c, node in enumerate(below):
        ports[index[node.parent]][c] = node.parent_port
        ports[index[node.position]][c] = UPSTREAM_PORT
    return IncidenceMatrix(rows, tuple((n.parent, n.position) for n in below), tuple(map(tuple, ports)))
