"""Reconstruction of parents and parent ports from ring order and open ports."""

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
