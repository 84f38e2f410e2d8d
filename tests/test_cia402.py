"""CiA 402 drives: the emulated drive's state machine as the profile has it, the master's side
walking it, the PDO mapping through SDOs, and the runtime over SOEM on `arm4_cia402`."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from plugwork.app.netns import EMULATOR_RET_US, emulated_link, skip_reason
from plugwork.bus.standard import cia402 as P
from plugwork.bus.master import drive as D
from plugwork.bus.slave.cia402_device import Cia402Device, Cia402Drive
from plugwork.bus.standard.objects import ObjectDictionary, ObjectError

SCALING = P.Scaling(131072, 100.0, 0.3)
soem = pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or "")


class _Drive:
    """An emulated drive alone: its AL state set by hand, its emergencies kept."""

    def __init__(self, device=Cia402Device(SCALING), al=0x08):
        self.al, self.emergencies = al, []
        self.od = ObjectDictionary()
        self.drive = Cia402Drive(device, self.od, lambda: self.al, lambda c, r: self.emergencies.append((c, r)))

    def set_up(self):
        """Mapped for torque, as a master does it in PRE-OP."""
        self.al = 0x02
        setup = D.set_up(self.od.read, self.od.write)
        self.al = 0x08
        self.drive.layouts()
        return setup

    def send(self, control, mode=P.CST, torque=0, commanded=True, watchdog=False):
        out = bytearray(self.drive.rx.size)
        self.drive.rx.pack({P.CONTROLWORD: control, P.MODES: mode, P.TARGET_TORQUE: torque}, out)
        result = self.drive.cycle(bytes(out), commanded, watchdog)
        return result

    @property
    def state(self):
        return P.state_of(self.drive.statusword())


def test_every_transition_of_the_drive_state_machine():
    d = _Drive()
    d.set_up()
    assert d.state == P.SWITCH_ON_DISABLED and d.drive.statusword() == 0x0240  # + remote
    walk = [  # (controlword, state after, the standard's transition)
        (P.SHUTDOWN, P.READY, 2), (P.SWITCH_ON, P.SWITCHED_ON, 3), (P.ENABLE_OPERATION, P.ENABLED, 4),
        (P.SWITCH_ON, P.SWITCHED_ON, 5), (P.SHUTDOWN, P.READY, 6), (P.ENABLE_OPERATION, P.ENABLED, "3+4"),
        (P.SHUTDOWN, P.READY, 8), (P.DISABLE_VOLTAGE, P.SWITCH_ON_DISABLED, 7),
        (P.SHUTDOWN, P.READY, 2), (P.SWITCH_ON, P.SWITCHED_ON, 3), (P.DISABLE_VOLTAGE, P.SWITCH_ON_DISABLED, 10),
        (P.SHUTDOWN, P.READY, 2), (P.ENABLE_OPERATION, P.ENABLED, "3+4"), (P.DISABLE_VOLTAGE, P.SWITCH_ON_DISABLED, 9),
        (P.SHUTDOWN, P.READY, 2), (P.QUICK_STOP, P.SWITCH_ON_DISABLED, 7),
        (P.SHUTDOWN, P.READY, 2), (P.ENABLE_OPERATION, P.ENABLED, "3+4"),
        (P.QUICK_STOP, P.SWITCH_ON_DISABLED, "11, option code 2"),
    ]
    for control, state, transition in walk:
        d.send(control)
        assert d.state == state, (transition, d.state)
    d.od.write(P.QUICK_STOP_OPTION, 0, (6).to_bytes(2, "little"))  # stay in quick stop active
    for control, state, transition in [(P.SHUTDOWN, P.READY, 2), (P.ENABLE_OPERATION, P.ENABLED, "3+4"),
                                       (P.QUICK_STOP, P.QUICK_STOP_ACTIVE, 11), (P.QUICK_STOP, P.QUICK_STOP_ACTIVE, "stays"),
                                       (P.ENABLE_OPERATION, P.ENABLED, 16), (P.QUICK_STOP, P.QUICK_STOP_ACTIVE, 11),
                                       (P.DISABLE_VOLTAGE, P.SWITCH_ON_DISABLED, 12)]:
        d.send(control)
        assert d.state == state, (transition, d.state)
    assert d.drive.statusword() & 0x0010 == 0  # voltage off


def test_torque_only_when_enabled_in_cst_and_not_halted():
    d = _Drive()
    d.set_up()
    for control in (P.SHUTDOWN, P.SWITCH_ON):
        assert d.send(control, torque=500) == (0.0, True)
    tau, hold = d.send(P.ENABLE_OPERATION, torque=500)
    assert not hold and tau == pytest.approx(500 / 1000 * 0.3 * 100)  # 15 N m at the output
    assert d.drive.statusword() == 0x1237  # enabled, voltage, remote, follows the command value
    assert d.send(P.ENABLE_OPERATION | P.HALT, torque=500)[1]  # halt: the drive holds
    assert d.drive.statusword() & P.TARGET_REACHED
    assert d.send(P.ENABLE_OPERATION, mode=P.CSP, torque=500)[1]  # another mode: no torque from 0x6071
    assert d.send(P.ENABLE_OPERATION, torque=500, commanded=False)[1]


def test_a_fault_its_reset_a_sticky_fault_and_the_watchdog():
    d = _Drive()
    d.set_up()
    for control in (P.SHUTDOWN, P.ENABLE_OPERATION):
        d.send(control)
    d.drive.fault(0x2310)
    assert d.state == P.FAULT and d.od.value(P.ERROR_CODE, 0) == 0x2310 and d.emergencies == [(0x2310, 0x01)]
    assert d.send(P.ENABLE_OPERATION)[1] and d.state == P.FAULT  # no command leaves fault but the reset
    d.send(P.FAULT_RESET)
    assert d.state == P.SWITCH_ON_DISABLED and d.od.value(P.ERROR_CODE, 0) == 0  # 15, on the rising edge
    for control in (P.SHUTDOWN, P.ENABLE_OPERATION):
        d.send(control)
    d.send(P.ENABLE_OPERATION, watchdog=True)  # the master's outputs stopped for longer than the watchdog
    assert d.state == P.FAULT and d.od.value(P.ERROR_CODE, 0) == 0x8130
    d.drive.fault(0x7500, sticky=True)
    for control in (P.DISABLE_VOLTAGE, P.FAULT_RESET) * 3:
        d.send(control)
    assert d.state == P.FAULT


def test_the_master_walks_a_drive_holds_it_as_described_and_says_when_it_drops():
    for hold_mode in ("halt", "quick_stop", "csp"):
        d = _Drive()
        setup = d.set_up()
        joint = D.Cia402Joint(setup, SCALING, hold_mode)
        if hold_mode == "csp":
            d.al = 0x02
            setup = D.set_up(d.od.read, d.od.write, csp_hold=True)
            d.al = 0x08
            d.drive.layouts()
            joint = D.Cia402Joint(setup, SCALING, hold_mode)

        def cycle(tau, hold, q=0.5):
            out = d.drive.cycle(joint.outputs(tau, hold), True, False)
            inputs = bytearray(d.drive.tx.size)
            d.drive.measured(q, 0.0, out[0], inputs)
            joint.inputs(bytes(inputs))
            return out

        for _ in range(4):
            cycle(0.0, True)
        assert joint.state == P.SWITCHED_ON  # held, waiting for the first torque
        for _ in range(3):
            cycle(3.0, False)
        assert joint.state == P.ENABLED and cycle(3.0, False) == (pytest.approx(3.0, abs=0.03), False)
        cycle(0.0, True)
        cycle(0.0, True)
        expected = {"halt": P.ENABLED, "quick_stop": P.SWITCH_ON_DISABLED, "csp": P.ENABLED}[hold_mode]
        assert joint.state == expected and joint.dropped == "", hold_mode
        if hold_mode == "csp":
            assert joint.mode == P.CSP and d.od.value(P.TARGET_POSITION, 0) == SCALING.counts(0.5)
        for _ in range(5):
            cycle(1.0, False)
        assert joint.state == P.ENABLED and joint.mode == P.CST, hold_mode
    d.drive.fault(0x2310)
    cycle(1.0, False)
    assert joint.dropped == 'the drive left operation enabled, now "fault", error code 0x2310 (current, device output side)'
    for _ in range(6):
        cycle(1.0, False)
    assert joint.state == P.ENABLED  # reset and walked up again
    d.drive.fault(0x2310, sticky=True)
    for _ in range(12):
        cycle(1.0, False)
    assert joint.stuck() == ('the drive stays in fault after 3 fault resets ("fault", error code 0x2310 '
                             '(current, device output side))')


def test_a_drive_walked_up_on_stale_inputs_while_the_runtime_holds_is_halted_not_let_fall():
    """Frames with a wrong working counter bring no inputs: the master's view of a drive stays
    "switched on" while its walk has taken it to "operation enabled". If the runtime holds
    meanwhile (it does, on stale data), the drive must get the halt bit: without it an
    enabled drive applies the target torque, 0, and the joint falls (measured before the
    fix: the fault campaign's elbow fell 20-246 mrad in 2 of 5 hot-plugs under load)."""
    d = _Drive()
    joint = D.Cia402Joint(d.set_up(), SCALING, "halt")

    def cycle(tau, hold, read=True):
        out = d.drive.cycle(joint.outputs(tau, hold), True, False)
        if read:
            inputs = bytearray(d.drive.tx.size)
            d.drive.measured(0.5, 0.0, out[0], inputs)
            joint.inputs(bytes(inputs))
        return out

    for _ in range(4):
        cycle(0.0, True)
    cycle(3.0, False, read=False)  # the runtime's first torque: the walk goes on from "switched on"
    for _ in range(20):  # the ring changes: no inputs come back, and the runtime holds
        torque, holding = cycle(0.0, True, read=False)
        assert holding, d.state  # enabled perhaps, but halted: the drive holds the joint itself
    assert d.state == P.ENABLED and joint.state == P.SWITCHED_ON  # as the stale view has it


def test_the_mapping_written_read_back_fixed_or_refused():
    d = _Drive()
    setup = d.set_up()
    assert setup.mapped == "written" and setup.outputs.entries == D.RX_NEEDED and setup.inputs.entries == D.TX_NEEDED
    assert setup.scaling == SCALING
    with pytest.raises(ObjectError, match="0x08000022"):  # the mapping changes in PRE-OP only
        d.od.write(P.RX_ASSIGN, 0, b"\0")
    d.al = 0x02
    with pytest.raises(ObjectError, match="0x06010003"):  # an assigned PDO is not rewritten
        d.od.write(P.RX_PDO, 1, P.entry_word((P.TARGET_TORQUE, 0, 16)).to_bytes(4, "little"))
    d.od.write(P.RX_ASSIGN, 0, b"\0")
    d.od.write(P.RX_PDO, 0, b"\0")
    d.od.write(P.RX_PDO, 1, P.entry_word((0x2000, 0, 32)).to_bytes(4, "little"))
    with pytest.raises(ObjectError, match="0x06040041"):  # not mappable
        d.od.write(P.RX_PDO, 0, b"\1")
    fixed = _Drive(Cia402Device(SCALING, fixed_mapping=True)).set_up()
    assert fixed.mapped == "fixed" and not fixed.outputs.missing(D.RX_NEEDED) and fixed.outputs.entries[-1] == (0, 0, 8)
    with pytest.raises(D.DriveSetupError, match=r"its fixed mapping lacks 0x6071:00 \(target torque\) \(16 bits\)"):
        _Drive(Cia402Device(SCALING, lacks=(P.TARGET_TORQUE,))).set_up()


def test_more_objects_mapped_as_a_description_asks():
    """Beyond the needed objects: inputs reported by name, outputs sent with their value; the
    emulated drive limits its torque demand to 0x6072 and adds 0x60B2 to it, as drives do."""
    d = _Drive()
    d.al = 0x02
    limit, offset = (P.MAX_TORQUE, 0, 16), (P.TORQUE_OFFSET, 0, 16)
    switches, current = (P.DIGITAL_INPUTS, 0, 32), (P.CURRENT, 0, 16)
    setup = D.set_up(d.od.read, d.od.write, extra_rx=(limit, offset), extra_tx=(switches, current))
    d.al = 0x08
    d.drive.layouts()
    assert setup.outputs.entries == D.RX_NEEDED + (limit, offset) and setup.inputs.entries[-2:] == (switches, current)
    joint = D.Cia402Joint(setup, SCALING, inputs=(("switches", switches), ("current", current)),
                          outputs=(("max_torque", limit, 100), ("torque_offset", offset, 20)))
    measured = bytearray(d.drive.tx.size)
    tau = 0.0
    for command in (2.0,) * 6:  # walked up to "operation enabled", then 2 N m asked (67 thousandths)
        d.drive.measured(0.0, 0.0, tau, measured)
        joint.inputs(bytes(measured))
        tau, hold = d.drive.cycle(joint.outputs(command, False), True, False)
    assert joint.state == P.ENABLED and not hold
    assert d.od.value(P.MAX_TORQUE, 0) == 100 and tau == pytest.approx(SCALING.torque(87))  # 67 + 20, within 100
    tau, _ = d.drive.cycle(joint.outputs(10.0, False), True, False)
    assert tau == pytest.approx(SCALING.torque(100))  # 333 + 20 asked: the drive's limit
    d.drive.switch_inputs(0b101)  # negative limit and home switch
    d.drive.measured(0.0, 0.0, tau, measured)
    joint.inputs(bytes(measured))
    assert joint.extras == {"switches": 0b101, "current": 100}
    d.al = 0x02
    with pytest.raises(D.DriveSetupError, match=r"refused the mapping: .*0x06040041"):
        D.set_up(d.od.read, d.od.write, extra_tx=((0x2001, 0, 32),))  # the drive has no such object to map
    with pytest.raises(D.DriveSetupError, match=r"max_torque: 70000 does not fit 0x6072:00 \(max torque\) \(u16\)"):
        D.Cia402Joint(setup, SCALING, outputs=(("max_torque", limit, 70000),))


def test_units_scaled_to_si_and_disagreements_named():
    s = P.Scaling(131072, 120.0, 0.45)
    assert s.position(131072 * 120) == pytest.approx(2 * np.pi)
    assert s.torque(1000) == pytest.approx(54.0) and s.permille(54.0) == 1000 and s.permille(1e6) == 32767
    assert s.disagreements(P.Scaling(131072, 100.0, 0.45)) == [
        "gear ratio (0x6091): drive 120, description 100"]


# ---- over SOEM, against the emulator on a veth pair (CI runs as root) ----------------------------

def _cli(*args):
    return subprocess.run([sys.executable, "-m", "plugwork", *args], capture_output=True, text=True, timeout=120)


@soem
def test_drives_mapped_over_soem_read_back_by_the_service_tools_and_refused_when_lacking(catalog):
    from plugwork.bus.master.soem import SoemBackend, SoemError
    from plugwork.bus.master.drive import cia402_expectation

    with emulated_link("--example", "arm4_cia402") as link:
        t0 = time.perf_counter()
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000, expect=cia402_expectation(catalog))
        took = time.perf_counter() - t0
        try:
            assert [j.setup.mapped for j in backend.joints] == ["written"] * 4 and backend.positions == [2, 3, 5, 7]
            assert all(j.state == P.SWITCHED_ON for j in backend.joints), [j.state for j in backend.joints]
            for _ in range(5):
                backend.write(np.zeros(4))
                backend.advance()
            assert [j.state for j in backend.joints] == [P.ENABLED] * 4 and backend.read().fresh
            # the medium elbows' description maps their switches (0x60FD) and sends a torque limit (0x6072)
            elbows = [serial for serial, p in zip(backend.serials, backend.positions) if p in (5, 7)]
            assert backend.drive_inputs() == {serial: {"digital_inputs": 0} for serial in elbows}
            assert link.send("digital-inputs 5 4") == "ok"  # its home switch
            for _ in range(5):
                backend.write(np.zeros(4))
                backend.advance()
            assert backend.drive_inputs()[elbows[0]] == {"digital_inputs": 4}
        finally:
            backend.close()
        print(f"4 CiA 402 drives mapped and switched on in {took:.2f} s")
        pdos = _cli("pdos", "--bus", f"soem:{link.iface}", "--slave", "5", "--json")
        assert pdos.returncode == 0, pdos.stderr
        found = json.loads(pdos.stdout)
        assert [(e["index"], e["bits"]) for e in found[0]["entries"]][-1] == (0x6072, 16)
        assert [(e["index"], e["bits"]) for e in found[1]["entries"]][-1] == (0x60FD, 32)
        pdos = _cli("pdos", "--bus", f"soem:{link.iface}", "--slave", "2", "--json")
        assert pdos.returncode == 0, pdos.stderr
        found = json.loads(pdos.stdout)
        assert [(p["direction"], p["index"]) for p in found] == [("outputs", 0x1600), ("inputs", 0x1A00)]
        assert [(e["index"], e["bits"]) for e in found[0]["entries"]] == [(0x6040, 16), (0x6060, 8), (0x6071, 16)]
        drives = _cli("drives", "--bus", f"soem:{link.iface}", "--json")
        assert drives.returncode == 0, drives.stderr
        listed = json.loads(drives.stdout)
        assert [d["position"] for d in listed] == [2, 3, 5, 7]
        assert listed[0]["state"] == "switch on disabled" and listed[0]["mode_name"] == "cyclic synchronous torque"
        assert link.send("device 3 fixed-mapping") == "ok"
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000)
        try:
            assert [j.setup.mapped for j in backend.joints] == ["written", "fixed", "written", "written"]
            for _ in range(5):
                backend.write(np.full(4, 1.0))
                backend.advance()
            assert [j.state for j in backend.joints] == [P.ENABLED] * 4
        finally:
            backend.close()
        assert link.send("device 5 lacks 6071") == "ok"
        with pytest.raises(SoemError, match=r"slave 5 \(joint_elbow_m_cia402\): its fixed mapping lacks 0x6071:00 "
                                            r"\(target torque\)"):
            SoemBackend(link.iface, cycle_timeout_us=20_000)
        shown = _cli("drives", "--bus", "soem:nosuchif0")
        assert shown.returncode == 2 and "nosuchif0" in shown.stderr


@soem
def test_the_papers_controller_on_cia402_drives_holds_draws_survives_faults_and_a_hot_plug(catalog, monkeypatch):
    from plugwork.bus.master import soem as S
    from plugwork.bus.master.soem import SoemBackend
    from plugwork.bus.master.drive import cia402_expectation
    from plugwork.control import PAPER_STACK
    from plugwork.drawing import DrawPlugin, Sheet, builtin, fit, plan_drawing
    from plugwork.runtime import ControllerPlugin, Runtime

    def until(rt, done, limit_s=5.0):
        for _ in range(int(limit_s / rt.period)):
            if done():
                return
            rt.cycle()
        raise AssertionError(f"the runtime did not get there in time (holding: {rt.hold_reason})")

    # the emulator is Python and steps MuJoCo: on a busy machine it answers a mailbox frame later
    # than SOEM's 2 ms wait for one (the drives' set-up is about 120 SDO transfers)
    monkeypatch.setitem(S.SOEM_TIMEOUTS, "ret", EMULATOR_RET_US)
    with emulated_link("--example", "arm4_cia402", "--plant", "mujoco", "--lockstep") as link:
        # this loop is unpaced and the emulator is Python: a watchdog with margin for a busy machine
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000, expect=cia402_expectation(catalog), watchdog_ms=250)
        try:
            control = ControllerPlugin(PAPER_STACK)
            draw = DrawPlugin(control)
            rt = Runtime(backend, catalog, [draw, control], watch_hz=20).start()
            until(rt, lambda: not rt.holding and all(j.state == P.ENABLED for j in backend.joints))
            rt.run(0.3)
            assert link.send("mark") == "ok"
            rt.run(1.0)
            held = json.loads(link.send("motion"))
            # the plugwork-layout arm's bound over SOEM (test_ethercat); measured 0.04 mm idle, 0.55 mm once
            # in ten runs with both cores kept busy
            assert held["tip_mm"] < 1.0 and held["holding"] == [], (held, [r.change or r.reason for r in rt.reconfigurations],
                                                                    backend.lost_frames, rt.stats.stale)
            dyn = rt.robot.dynamics
            sheet = Sheet.horizontal([0.45, -0.06, 0.10], 0.12, 0.12)
            tl = plan_drawing(sheet, fit(builtin("square"), sheet), dyn.frame_pose(dyn.frame_id("ee_A"), rt.api.q), rt.period)
            rt.run(0.5)  # planning stalled this unpaced loop: the drives' watchdog faults, seen at a poll,
            until(rt, lambda: not rt.holding)  # reset, and the robot resumed
            draw.begin(rt, tl)
            while draw.active:
                rt.cycle()
            assert not draw.aborted, (draw.aborted, [r.change or r.reason for r in rt.reconfigurations])
            m = tl.pen_down & ~np.isnan(draw.actual[:, 0])
            err = np.linalg.norm(sheet.to_sheet(draw.actual[m]) - sheet.to_sheet(tl.position[m]), axis=1)
            print(f"square on CiA 402 drives: max {err.max() * 1e3:.2f} mm, rms {np.sqrt((err ** 2).mean()) * 1e3:.2f} mm")
            assert err.max() < 3.5e-3  # the plugwork-dialect arm's bound (measured 1.7 mm, rms 0.4 mm)

            assert link.send("fault 3 2310") == "ok"  # a drive faults: held, named, reset, resumed
            until(rt, lambda: rt.holding)
            assert "slave 3 (joint_elbow_l_cia402)" in rt.hold_reason and "0x2310" in rt.hold_reason, rt.hold_reason
            until(rt, lambda: not rt.holding)
            assert rt.reconfigurations[-1].change.startswith("resumed")

            assert link.send("fault 5 4310 sticky") == "ok"  # one that stays in fault: held, saying so
            until(rt, lambda: "stays in fault" in rt.hold_reason)
            assert 'slave 5 (joint_elbow_m_cia402): the drive stays in fault after 3 fault resets' in rt.hold_reason
            assert link.send("power-cycle elbow") == "ok"  # replaced: a fresh drive, set up again
            until(rt, lambda: not rt.holding and all(j.state == P.ENABLED for j in backend.joints), 10.0)

            assert link.send("insert extra joint_elbow_m_cia402 fore_link output") == "ok"
            until(rt, lambda: rt.robot.dof == 5 and not rt.holding, 10.0)
            rt.run(0.3)
            assert len(backend.joints) == 5 and all(j.state == P.ENABLED for j in backend.joints)
            assert json.loads(link.send("motion"))["holding"] == []
        finally:
            backend.close()
