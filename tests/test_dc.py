"""Distributed clocks: the emulated ESC's DC unit as the silicon behaves (receive times,
offset, delay, the time control loop, SYNC0), SOEM's configuration of it through plugwork's
backend, and the master's phase lock on the reference clock."""

from __future__ import annotations

import json
import logging
import struct

import numpy as np
import pytest

from plugwork.app.netns import EMULATOR_RET_US, emulated_link, skip_reason
from plugwork.bus.master import dc
from plugwork.bus.standard import sync
from plugwork.bus.standard import registers as R
from plugwork.bus.slave.dc_clock import LINK_NS, DcClock, wire_times

needs_netns = pytest.mark.skipif(bool(skip_reason()), reason=skip_reason() or "")


def test_the_receive_times_follow_the_frame_through_the_tree():
    """A frame reaches each ESC later than its parent, and comes back into a parent's port
    only after it went through everything behind that port."""
    from plugwork.bus.slave.virtual import build_virtual_bus
    from plugwork.catalog import load_catalog
    from plugwork.examples import load_example

    ring = build_virtual_bus(load_example("hub_tree"), load_catalog()).ring()
    times = wire_times(ring[0])
    for esc in ring:
        t = times[id(esc)]
        for port, child in esc.links.items():
            c = times[id(child)]
            assert c[0] >= t[4] + LINK_NS  # it went through the parent's processing unit first
            assert t[port] > max(times[id(e)][0] for e in _subtree(child))  # back after all of them
            assert t[port] >= c[0] + LINK_NS
    assert len({times[id(e)][0] for e in ring}) == len(ring)


def _subtree(esc):
    yield esc
    for child in esc.links.values():
        yield from _subtree(child)


def test_the_propagation_delays_come_from_the_receive_times_on_any_tree():
    """`dc.propagation_delays` from the port times one frame latched, on the shipped trees and
    random ones up to 24 slaves: each slave's delay is the frame's time from the reference's
    processing unit to its own, within the ESCs' internal forwarding that no master can see
    (a few INTERNAL_NS per hop)."""
    import random

    from plugwork.bus.slave.dc_clock import INTERNAL_NS
    from plugwork.assembly.random_trees import random_assembly
    from plugwork.bus.slave.virtual import build_virtual_bus
    from plugwork.catalog import load_catalog
    from plugwork.examples import example_names, load_example

    catalog, rng = load_catalog(), random.Random(11)
    assemblies = [load_example(name) for name in example_names()]
    assemblies += [random_assembly(catalog, rng.randint(2, 24), rng, name=f"random{i}") for i in range(30)]
    worst = 0
    for assembly in assemblies:
        ring = build_virtual_bus(assembly, catalog).ring()
        times = wire_times(ring[0])
        position = {id(e): p for p, e in enumerate(ring, start=1)}
        parents = {position[id(c)]: (position[id(e)], port) for e in ring for port, c in e.links.items()}
        open_ports = {position[id(e)]: (0, *e.links) for e in ring}
        delays = dc.propagation_delays(1, parents, open_ports, {position[id(e)]: times[id(e)][:4] for e in ring})
        assert set(delays) == set(range(1, len(ring) + 1)), assembly.name
        depth = {1: 0}
        for p in sorted(parents):
            depth[p] = depth[parents[p][0]] + 1
        for esc in ring:
            p = position[id(esc)]
            error = delays[p] - (times[id(esc)][4] - times[id(ring[0])][4])
            assert abs(error) <= 3 * INTERNAL_NS * depth[p], (assembly.name, p, error)
            worst = max(worst, abs(error))
    assert worst > 0  # the internal forwarding is there, and unseen, as on real ESCs


def test_the_time_control_loop_follows_the_reference_and_sync0_starts_only_in_the_future():
    """An ESC whose crystal runs 20 ppm fast, given the reference's time every millisecond
    (as an FRMW does), follows it within a few ns in under a second; SYNC0 then
    pulses at the start time and every cycle, and a start time already past never comes."""
    mem = bytearray(R.REGISTER_SPACE)
    clock = DcClock(mem, seed=1, host_ns=0)
    clock.drift = 20e-6
    reference = lambda t: 5_000_000 + t  # noqa: E731  the reference's system time at host time t
    struct.pack_into("<Q", mem, R.DC_SYSTEM_TIME_OFFSET, (reference(0) - clock.local(0)) % (1 << 64) + 3_000)
    differences = []
    for k in range(1, 1000):
        clock.now = k * 1_000_000
        mem[R.DC_SYSTEM_TIME:R.DC_SYSTEM_TIME + 8] = struct.pack("<Q", reference(clock.now))
        clock.written(R.DC_SYSTEM_TIME, bytes(mem[R.DC_SYSTEM_TIME:R.DC_SYSTEM_TIME + 8]))
        differences.append(dc.difference_ns(struct.unpack_from("<I", mem, R.DC_SYSTEM_TIME_DIFFERENCE)[0]))
    assert differences[0] == pytest.approx(3_000, abs=50)  # the offset's 3 µs error, seen
    assert max(abs(d) for d in differences[800:]) < 3, differences[800:810]
    # SYNC0: a start in the future pulses there, then every cycle
    now = clock.system(clock.now)
    struct.pack_into("<Q", mem, R.DC_START_TIME, now + 100_000_000)
    struct.pack_into("<I", mem, R.DC_SYNC0_CYCLE, 1_000_000)
    clock.written(R.DC_START_TIME, bytes(mem[R.DC_START_TIME:R.DC_START_TIME + 8]))
    mem[R.DC_ACTIVATION] = 0x03
    clock.written(R.DC_ACTIVATION, b"\x03")
    assert clock.sync0_active and clock.sync0_cycle_ns == 1_000_000
    clock.now += 150_500_000  # 50.5 cycles after the start
    clock.refresh(R.DC_START_TIME, 8)
    assert struct.unpack_from("<Q", mem, R.DC_START_TIME)[0] == now + 100_000_000 + 51 * 1_000_000
    struct.pack_into("<Q", mem, R.DC_START_TIME, clock.system(clock.now) - 1)  # already past
    clock.written(R.DC_START_TIME, bytes(mem[R.DC_START_TIME:R.DC_START_TIME + 8]))
    clock.written(R.DC_ACTIVATION, b"\x03")
    assert not clock.sync0_active


def test_the_phase_lock_brings_the_masters_frames_to_their_point_of_the_cycle():
    """A master whose cycles start at a random phase of SYNC0 and whose clock runs 50 ppm
    slow reaches SHIFT_NS after SYNC0 and stays there."""
    cycle = 1_000_000
    lock = dc.PhaseLock(cycle)
    t, errors = 731_000.0, []  # the reference clock's time of the first frame
    for _ in range(3000):
        t += cycle * (1 + 50e-6) + lock.update(int(t)) * 1e9
        errors.append(lock.error_ns)
    assert abs(errors[0]) > 100_000
    assert max(abs(e) for e in errors[-1000:]) < 2_000, errors[-5:]


def test_a_drive_set_to_sync0_refuses_safe_op_while_sync0_does_not_run():
    """ETG.1020: 0x1C32:01 = 2 (DC SYNC0) asks for SYNC0; without it the drive refuses SAFE-OP
    with AL status 0x0030, and with a cycle shorter than 0x1C32:05 with 0x0035."""
    from plugwork.bus.slave.virtual import build_virtual_bus
    from plugwork.catalog import load_catalog
    from plugwork.examples import load_example

    esc = next(e for e in build_virtual_bus(load_example("arm4_cia402"), load_catalog()).ring() if e.drive is not None)

    def request(state: int) -> tuple[int, int]:
        esc.write(R.AL_CONTROL, struct.pack("<H", state))
        return esc.read_u16(R.AL_STATUS), esc.read_u16(R.AL_STATUS_CODE)

    assert request(R.AL_PREOP) == (R.AL_PREOP, 0)
    esc.objects.write(sync.SM_OUTPUT_PARAMETER, sync.SYNC_MODE, struct.pack("<H", sync.DC_SYNC0))
    sizes = esc.drive.shipped_layouts(esc.device)
    for sm, layout in ((2, sizes[0]), (3, sizes[1])):
        struct.pack_into("<H", esc.mem, R.SM0 + R.SM_LENGTH * sm + 2, layout.size)  # the master's SM setup
        esc.mem[R.SM0 + R.SM_LENGTH * sm + R.SM_ACTIVATE] = 0x01
    assert request(R.AL_SAFEOP) == (R.AL_PREOP | R.AL_ERROR, 0x0030)
    clock = esc.clock
    clock.now = 0
    esc.write(R.DC_START_TIME, struct.pack("<Q", clock.system(0) + 10**8))
    esc.write(R.DC_SYNC0_CYCLE, struct.pack("<I", 100_000))  # below the drive's 125 µs
    esc.write(R.DC_ACTIVATION, b"\x03")
    assert request(R.AL_SAFEOP) == (R.AL_PREOP | R.AL_ERROR, 0x0030)  # the error stays until acknowledged
    assert request(R.AL_SAFEOP | R.AL_ACKNOWLEDGE) == (R.AL_PREOP | R.AL_ERROR, 0x0035)
    esc.write(R.DC_SYNC0_CYCLE, struct.pack("<I", 1_000_000))
    assert request(R.AL_SAFEOP | R.AL_ACKNOWLEDGE) == (R.AL_SAFEOP, 0)
    assert esc.objects.value(sync.SM_OUTPUT_PARAMETER, sync.CYCLE_TIME) == 1_000_000  # it says what it runs at


@needs_netns
def test_over_soem_the_clocks_lock_below_a_microsecond_and_the_drives_run_on_sync0(catalog, monkeypatch):
    """arm4_cia402: SOEM's configdc, the start's burst, SYNC0 on the four drives at the loop
    period; the system-time differences stay below 1 µs while the loop runs, as the ESCs
    report them (0x092C) and as they are (the emulator's own clocks)."""
    from plugwork.bus.master import soem as S
    from plugwork.bus.master.soem import SoemBackend
    from plugwork.bus.master.drive import cia402_expectation

    monkeypatch.setitem(S.SOEM_TIMEOUTS, "ret", EMULATOR_RET_US)
    with emulated_link("--example", "arm4_cia402") as link:
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000, expect=cia402_expectation(catalog), watchdog_ms=250)
        try:
            assert backend.dc and backend.dc_sync_error_ns is not None and backend.dc_sync_error_ns <= S.LOCK_NS
            reported = []
            for k in range(1500):
                backend.write(np.zeros(4), np.ones(4, dtype=bool))
                backend.advance()
                if k % 100 == 99:
                    backend.snapshot()
                    reported.append(backend.dc_sync_error_ns)
            clocks = json.loads(link.send("clocks"))
            assert max(reported) < 1000, reported
            assert max(abs(c["difference_ns"]) for c in clocks) < 1000, clocks
            running = {c["position"]: c["sync0_cycle_ns"] for c in clocks if c["sync0_cycle_ns"]}
            assert running == {2: 1_000_000, 3: 1_000_000, 5: 1_000_000, 7: 1_000_000}, clocks
            s = backend.master.slaves[1]
            assert s._fprd(R.DC_ACTIVATION, 1)[0] == 0x03
            assert struct.unpack("<I", s._fprd(R.DC_SYNC0_CYCLE, 4))[0] == 1_000_000
            assert all(abs(backend.phase.error_ns) < 500_000 for _ in range(1))
        finally:
            backend.close()


@needs_netns
@pytest.mark.parametrize("seed", [7, 8, 9])
def test_frames_lost_while_the_clocks_are_configured_do_not_leave_a_clock_off(catalog, seed):
    """3 % of the frames lost at the start. SOEM's configdc does not check its answers: a lost
    one leaves an offset or a delay made of another reading, or the reference taken for a slave
    without a clock, and the clocks lock to a wrong time while 0x092C reads 0. The start
    measures them again: every clock follows the reference within 1 µs as the clocks truly are
    (the emulator's own), not only as the slaves report it."""
    from plugwork.bus.master.soem import SoemBackend

    with emulated_link("--example", "arm4_pen", "--drop", "0.03", "--seed", str(seed)) as link:
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000, scan_timeout=30)
        try:
            for _ in range(300):
                backend.advance()
            clocks = json.loads(link.send("clocks"))
            assert backend.dc and len(clocks) == 8
            assert max(abs(c["difference_ns"]) for c in clocks) < 1000, clocks
        finally:
            backend.close()


@needs_netns
def test_without_distributed_clocks_the_bus_runs_in_free_run_and_says_so_once(catalog, caplog):
    from plugwork.bus.master.soem import SoemBackend

    with emulated_link("--example", "arm4_pen", "--no-dc") as link, caplog.at_level(logging.WARNING):
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000)
        try:
            assert not backend.dc and backend.dc_sync_error_ns is None and backend.phase is None
            backend._restart()  # enumerated again: not said again
            backend.advance()
            assert backend._state.fresh
        finally:
            backend.close()
    said = [r.message for r in caplog.records if "distributed clocks" in r.message]
    assert len(said) == 1 and "no slave supports distributed clocks: the bus runs in free run" in said[0]


@needs_netns
def test_a_clock_that_cannot_lock_is_named_and_the_bus_is_left_in_init(catalog, monkeypatch):
    """A crystal 500 ppm off (the ESC's loop slews 100 ppm at most): the start refuses the bus
    naming the slave and its register, and takes every slave back to INIT."""
    from plugwork.bus.master import soem as S
    from plugwork.bus.master.soem import SoemBackend, SoemError
    from plugwork.bus.master.drive import cia402_expectation

    monkeypatch.setitem(S.SOEM_TIMEOUTS, "ret", EMULATOR_RET_US)
    with emulated_link("--example", "arm4_cia402") as link:
        assert link.send("crystal 3 500") == "ok"
        with pytest.raises(SoemError, match=r"slave 3 \(joint_elbow_l_cia402\): its distributed clock did not lock "
                                            r"to the reference within 2 s \(system-time difference \d+ ns, 0x092C\)"):
            SoemBackend(link.iface, cycle_timeout_us=20_000, expect=cia402_expectation(catalog), watchdog_ms=250)
        assert json.loads(link.send("states")) == [R.AL_INIT] * 8
