"""Random trees: assembly -> virtual ring -> snapshot -> reconstruction gives the assembly back."""

import json
import random

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from plugwork.bus import build_virtual_bus, parse_snapshot
from plugwork.assembly.random_trees import random_assembly
from plugwork.catalog import group_modules
from plugwork.errors import PlugworkError, TopologyError
from plugwork.topology import reconstruct

TREES = settings(max_examples=2500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
CORRUPTIONS = settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
seeds = st.integers(0, 2**32 - 1)
sizes = st.integers(1, 48)


def _truth(bus):
    """Parent position and port of every slave, read off the ESC wiring (not the ring)."""
    ring = bus.ring()
    pos = {id(esc): i for i, esc in enumerate(ring, start=1)}
    return [(i, pos[id(e.upstream[0])] if e.upstream else 0, e.upstream[1] if e.upstream else None) for i, e in enumerate(ring, 1)]


@TREES
@given(seed=seeds, n=sizes)
def test_reconstruction_recovers_every_tree(extra_catalog, seed, n):
    asm = random_assembly(extra_catalog, n, random.Random(seed))
    bus = build_virtual_bus(asm, extra_catalog)
    snapshot = bus.snapshot()
    tree = reconstruct(snapshot)
    assert tree.edges() == _truth(bus)

    # module level: every unit hangs on the parent and connector the assembly says
    modules = group_modules(tree, extra_catalog)
    label_of = {bus.units[m.name][0].identity.serial: m.name for m in asm.modules}
    got = {
        label_of[m.serial]: (None if m.parent is None else label_of[modules.modules[m.parent].serial], m.connector)
        for m in modules.modules
    }
    assert got == {m.name: (m.parent, m.connector) for m in asm.modules}
    assert all(len(m.slaves) == len(m.description.escs) for m in modules.modules)


def _records(snapshot):
    return json.loads(snapshot.to_json())["slaves"]


def _result(records, catalog):
    tree = reconstruct(parse_snapshot({"slaves": records}))
    return tree.edges(), [(m.description.name, m.parent, m.connector) for m in group_modules(tree, catalog).modules]


@CORRUPTIONS
@given(seed=seeds, n=sizes, data=st.data())
def test_toggling_one_port_is_always_reported(extra_catalog, seed, n, data):
    snapshot = build_virtual_bus(random_assembly(extra_catalog, n, random.Random(seed)), extra_catalog).snapshot()
    records = _records(snapshot)
    i = data.draw(st.integers(0, len(records) - 1))
    port = data.draw(st.integers(0, 3))
    open_now = set(snapshot.slaves[i].ports_open) ^ {port}
    records[i].pop("dl_status")
    records[i]["open_ports"] = sorted(open_now)
    try:
        _result(records, extra_catalog)
    except TopologyError:
        return
    raise AssertionError(f"toggling port {port} of slave {i + 1} went unnoticed")


@CORRUPTIONS
@given(seed=seeds, n=sizes, data=st.data())
def test_bit_flips_give_an_error_or_the_same_tree(extra_catalog, seed, n, data):
    """One flipped bit in a slave's DL status or port descriptor. (Two can close one port and
    open another of the same slave: a valid tree of another cabling that no single reading
    can tell from a re-cabling; the scan's two readings that must agree catch those.)"""
    snapshot = build_virtual_bus(random_assembly(extra_catalog, n, random.Random(seed)), extra_catalog).snapshot()
    records = _records(snapshot)
    truth = _result(records, extra_catalog)
    i = data.draw(st.integers(0, len(records) - 1))
    field, bits = data.draw(st.sampled_from([("dl_status", 16), ("port_descriptor", 8)]))
    records[i][field] ^= 1 << data.draw(st.integers(0, bits - 1))
    try:
        got = _result(records, extra_catalog)
    except PlugworkError:
        return
    assert got == truth


@CORRUPTIONS
@given(seed=seeds, n=sizes, data=st.data())
def test_malformed_fields_are_clear_errors(extra_catalog, seed, n, data):
    snapshot = build_virtual_bus(random_assembly(extra_catalog, n, random.Random(seed)), extra_catalog).snapshot()
    records = _records(snapshot)
    i = data.draw(st.integers(0, len(records) - 1))
    field = data.draw(st.sampled_from(sorted(records[i])))
    how = data.draw(st.sampled_from(["drop", "string", "negative", "huge", "null"]))
    if how == "drop":
        del records[i][field]
    else:
        records[i][field] = {"string": "x", "negative": -1, "huge": 2**40, "null": None}[how]
    try:
        _result(records, extra_catalog)
    except PlugworkError as e:
        assert f"position {i + 1}" in str(e) or f"slave {i + 1}" in str(e), str(e)
        return
    raise AssertionError(f"{how} on {field} of slave {i + 1} went unnoticed")
