"""Reconstruction of parents and parent ports from ring order and open ports."""

import json
import re

import pytest

from plugwork.bus import parse_snapshot
from plugwork.errors import TopologyError
from plugwork.topology import reconstruct


def snap(*masks, descriptor=0xFF):
    """Snapshot from open-port bit masks (bit p = port p open), in ring order."""
    return parse_snapshot(
        {
            "slaves": [
                {
                    "position": i,
                    "open_ports": [p for p in range(4) if m >> p & 1],
                    "port_descriptor": descriptor,
                    "vendor_id": 1,
                    "product_code": 0x01010301,
                    "revision": 1,
                    "serial": i,
                }
                for i, m in enumerate(masks, start=1)
            ]
        }
    )


@pytest.mark.parametrize(
    "masks, expected",
    [
        # DESIGN.md §2: same ring order H, A, B; only the masks differ
        ((0b1001, 0b0011, 0b0001), [(1, 0, None), (2, 1, 3), (3, 2, 1)]),  # one chain
        ((0b1011, 0b0001, 0b0001), [(1, 0, None), (2, 1, 3), (3, 1, 1)]),  # two branches
        ((0b0111, 0b0001, 0b0001), [(1, 0, None), (2, 1, 1), (3, 1, 2)]),
        ((0b0011, 0b0011, 0b0001), [(1, 0, None), (2, 1, 1), (3, 2, 1)]),
    ],
)
def test_same_ring_order_different_trees(masks, expected):
    assert reconstruct(snap(*masks)).edges() == expected


def test_chain_of_port_2_modules():
    tree = reconstruct(snap(0b0101, 0b0101, 0b0101, 0b0101, 0b0001))
    assert tree.edges() == [(1, 0, None), (2, 1, 2), (3, 2, 2), (4, 3, 2), (5, 4, 2)]


def test_children_in_processing_order_3_1_2():
    # a hub with all three ports open: the ring meets port 3's child first, then 1, then 2
    tree = reconstruct(snap(0b1111, 0b0001, 0b0001, 0b0001))
    assert [n.parent_port for n in tree.nodes[1:]] == [3, 1, 2]


def test_nested_junctions():
    # H(0,1,2,3) -> [port3: J(0,1,2) -> (x, y)], [port1: z], [port2: w]
    tree = reconstruct(snap(0b1111, 0b0111, 0b0001, 0b0001, 0b0001, 0b0001))
    assert tree.edges() == [(1, 0, None), (2, 1, 3), (3, 2, 1), (4, 2, 2), (5, 1, 1), (6, 1, 2)]


@pytest.mark.parametrize(
    "masks, message",
    [
        ((0b1001, 0b0010), "slave 2: port 0 is not open"),
        ((0b0011, 0b0001, 0b0001), "slave 3: more slaves than open ports"),
        ((0b0111, 0b0001), "open port with nothing behind it: slave 1 port(s) [2]"),
        ((0b0001, 0b0001), "slave 2: more slaves than open ports"),
    ],
)
def test_inconsistent_rings_are_reported(masks, message):
    with pytest.raises(TopologyError, match=re.escape(message)):
        reconstruct(snap(*masks))


def test_open_port_that_is_not_implemented():
    with pytest.raises(TopologyError, match=r"slave 1: port\(s\) \[3\] open but not implemented"):
        reconstruct(snap(0b1001, 0b0001, descriptor=0x0F))


def test_empty_ring():
    with pytest.raises(TopologyError, match="no slaves"):
        reconstruct(parse_snapshot({"slaves": []}))


def test_a_reading_met_again_gets_the_tree_built_then():
    """χ is built once per reading: the same snapshot read again (the SOEM scan checks each
    reading, then the runtime models the one it returned) gets that χ, not a new walk; another
    reading gets its own, and a reading that makes no tree is refused every time."""
    first = reconstruct(snap(0b1001, 0b0011, 0b0001))
    again = reconstruct(parse_snapshot(json.loads(snap(0b1001, 0b0011, 0b0001).to_json())))  # equal, built anew
    assert again is first
    other = reconstruct(snap(0b1011, 0b0001, 0b0001))
    assert other is not first and other.edges() != first.edges()
    for _ in range(2):
        with pytest.raises(TopologyError, match="not implemented"):
            reconstruct(snap(0b1001, 0b0001, descriptor=0x0F))


def test_the_incidence_matrix_is_chi_in_the_papers_compact_form():
    """Robots A and B of the paper's Fig. 4 (one ring order, a torso on ports 0, 1, 3 or 0, 1,
    2): different matrices. In each, a column per connection with the parent's port and the
    child's port 0, and every open port of a slave on exactly one connection but the
    master's."""
    from plugwork.topology import incidence_matrix

    torso_a, torso_b = 0b1011, 0b0111
    rings = {name: snap(0b0011, torso, 0b0011, 0b0001, 0b0011, 0b0001) for name, torso in (("A", torso_a), ("B", torso_b))}
    aims = {name: incidence_matrix(reconstruct(s)) for name, s in rings.items()}
    assert aims["A"].columns == aims["B"].columns == ((1, 2), (2, 3), (3, 4), (2, 5), (5, 6))
    assert [r[1] for r in aims["A"].ports] == [None, 3, 0, None, None, None]  # A: the first arm on the torso's port 3,
    assert [r[3] for r in aims["A"].ports] == [None, 1, None, None, 0, None]  # the second on its port 1
    assert [r[1] for r in aims["B"].ports] == [None, 1, 0, None, None, None]  # B: on ports 1 and 2
    assert [r[3] for r in aims["B"].ports] == [None, 2, None, None, 0, None]
    assert aims["A"].ports != aims["B"].ports
    for name, aim in aims.items():
        tree = reconstruct(rings[name])
        for column, ((parent, child), node) in enumerate(zip(aim.columns, tree.nodes[1:])):
            entries = {aim.rows[r]: row[column] for r, row in enumerate(aim.ports) if row[column] is not None}
            assert entries == {parent: node.parent_port, child: 0}
        for r, row in zip(aim.rows, aim.ports):
            used = sorted(p for p in row if p is not None)
            assert used == sorted(p for p in tree.node(r).open_ports if not (r == 1 and p == 0))
    text = aims["A"].text({1: "base"})
    assert text.splitlines()[0].split() == ["1→2", "2→3", "3→4", "2→5", "5→6"]
    assert text.splitlines()[1].split() == ["slave", "1", "base", "1", "·", "·", "·", "·"]


def test_topology_prints_the_incidence_matrix(tmp_path, capsys):
    import json

    from plugwork.app.cli import main

    assert main(["snapshot", "--example", "hub_tree"]) == 0
    path = tmp_path / "hub.json"
    path.write_text(capsys.readouterr().out)
    assert main(["topology", str(path), "--aim", "--json"]) == 0
    aim = json.loads(capsys.readouterr().out)["aim"]
    assert len(aim["rows"]) == 10 and len(aim["columns"]) == 9
    hub = next(r for r, row in zip(aim["rows"], aim["ports"]) if sum(p is not None for p in row) == 3)
    assert sorted(p for p in aim["ports"][hub - 1] if p is not None) == [0, 2, 3]
    assert main(["topology", str(path), "--aim"]) == 0
    assert "5→9" in capsys.readouterr().out
