"""SOEM, a real EtherCAT master, against emulated modules over a veth pair (CI runs as root)."""

import random
import re
from contextlib import contextmanager

import numpy as np
import pytest
import yaml

from conftest import EXAMPLES
from plugwork.app.netns import EMULATOR_RET_US, emulated_link, skip_reason
from plugwork.bus import build_virtual_bus
from plugwork.bus.backends import read_assembly
from plugwork.assembly.random_trees import random_assembly
from plugwork.bus.master.soem import SoemBackend, SoemError, frame_patience, measure_roundtrip, read_soem
from plugwork.control import PAPER_STACK
from plugwork.examples import load_example
from plugwork.model import build_robot
from plugwork.runtime import ControllerPlugin, Runtime
from plugwork.topology import reconstruct

pytestmark = pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or "")

#: the emulator is Python and steps MuJoCo per frame: give it more than a real ESC needs
SLOW_PEER_US = 20_000


def _truth(bus):
    ring = bus.ring()
    pos = {id(e): i for i, e in enumerate(ring, start=1)}
    return [(i, pos[id(e.upstream[0])] if e.upstream else 0, e.upstream[1] if e.upstream else None)
            for i, e in enumerate(ring, start=1)]


@pytest.mark.slow
def test_every_example_and_random_trees_through_soem(catalog, tmp_path):
    with emulated_link("--example", EXAMPLES[0]) as link:
        cases = [(name, load_example(name)) for name in EXAMPLES]
        rng = random.Random(5)
        cases += [(f"random{i}", random_assembly(catalog, rng.randint(2, 24), rng, name=f"random{i}")) for i in range(24)]
        for name, assembly in cases:
            path = tmp_path / f"{name}.yaml"
            path.write_text(yaml.safe_dump(assembly.model_dump(mode="json")))
            assert link.send(f"load {path}") == "ok"
            snapshot = read_soem(link.iface)
            bus = build_virtual_bus(assembly, catalog)
            assert reconstruct(snapshot).edges() == _truth(bus), name
            virtual = read_assembly(assembly, catalog).snapshot
            assert build_robot(snapshot, catalog).urdf == build_robot(virtual, catalog).urdf, name


def test_process_data_in_op(catalog):
    with emulated_link("--example", "arm5_pen", "--plant", "mujoco", "--lockstep") as link:
        backend = SoemBackend(link.iface, cycle_timeout_us=SLOW_PEER_US)
        try:
            assert len(backend.drives) == 5 and backend.expected_wkc == 15  # 5 drives x (read + write)
            assert all(s.state == 8 for s in backend.master.slaves) or backend.master.read_state() == 8
            robot = build_robot(read_assembly(load_example("arm5_pen"), catalog).snapshot, catalog)
            order = [backend.serials.index(j.serial) for j in robot.joints]
            for _ in range(3000):  # gravity compensation from the measured joints keeps the arm up
                q = backend.read().q[order]
                tau = np.empty(5)
                tau[order] = robot.dynamics.gravity(q)
                backend.write(tau)
                backend.advance()
            # every frame that came back had the expected counter; the Python emulator may
            # miss a cycle's deadline now and then on a loaded 2-core machine
            assert backend.wkc_errors == 0 and backend.lost_frames <= 3
            np.testing.assert_allclose(backend.read().q[order], robot.q_home, atol=0.05)
        finally:
            backend.close()


def _motion(link):
    import json

    return json.loads(link.send("motion"))


def _until(rt, done, limit_s=5.0):
    for _ in range(int(limit_s / rt.period)):
        if done():
            return
        rt.cycle()
    raise AssertionError("the runtime did not get there in time")


@contextmanager
def _arm_over_soem(catalog):
    """The runtime with the paper's controller over SOEM, on the emulated 4-DOF arm and its
    MuJoCo twin, after half a second of holding its pose: (link, backend, runtime, controller).
    The twin in lockstep: this loop is unpaced, and a busy machine's stalls are not the master's."""
    with emulated_link("--example", "arm4_pen", "--plant", "mujoco", "--lockstep") as link, frame_patience(EMULATOR_RET_US):
        backend = SoemBackend(link.iface, cycle_timeout_us=SLOW_PEER_US)
        try:
            control = ControllerPlugin(PAPER_STACK)
            rt = Runtime(backend, catalog, [control]).start()
            rt.run(0.5)
            yield link, backend, rt, control
        finally:
            backend.close()


def test_runtime_follows_a_hot_plug_through_soem_and_the_arm_stays_put(catalog):
    with _arm_over_soem(catalog) as (link, backend, rt, control):
        assert rt.robot.dof == 4 and link.send("mark") == "ok"
        assert link.send("insert extra joint_elbow_m fore_link output") == "ok"
        _until(rt, lambda: rt.robot.dof == 5 and not rt.holding)
        moved = _motion(link)
        # the drives held through the change and the re-enumeration (measured ~0.1 mrad, ~0.2 mm)
        assert moved["joint_mrad"] < 1.0 and moved["tip_mm"] < 1.0, moved
        assert control.controller.model.nv == 5 and rt.reconfigurations[-1].ok
        assert rt.stats.stale > 0  # the units reset by the insertion were seen, and held for
        rt.run(0.5)  # the drives' watchdogs armed again, one a cycle (holding meanwhile), then they follow
        assert _motion(link)["holding"] == []
        assert backend.wkc_errors <= 3 and backend.lost_frames <= 3
        assert control.controller.status.fallbacks == 0


def test_drives_hold_when_the_master_stalls_and_follow_again(catalog):
    """The process-data watchdog: with no references for longer than it, every drive holds
    and its slave falls to SAFE-OP with AL status code 0x001B, as commercial slaves do; the
    master's poll sees it, holds the robot saying so, acknowledges, and brings the bus back
    to OP, where the drives follow again."""
    import json
    import time

    with _arm_over_soem(catalog) as (link, backend, rt, _):
        assert link.send("mark") == "ok" and _motion(link)["holding"] == []
        time.sleep(0.6)  # the master stops: no frame for 12 watchdog times
        stalled = _motion(link)
        assert stalled["holding"] == list(backend.serials), stalled
        assert stalled["joint_mrad"] < 2.0, stalled
        drives = [p - 1 for p in backend.positions]
        assert [json.loads(link.send("states"))[i] for i in drives] == [4] * len(drives)  # SAFE-OP
        _until(rt, lambda: rt.holding)
        assert "fell to SAFE-OP+ERROR, AL status code 0x001B" in rt.hold_reason, rt.hold_reason
        _until(rt, lambda: not rt.holding and _motion(link)["holding"] == [])  # the drives follow again
        assert json.loads(link.send("states")) == [8] * len(backend.master.slaves)
        assert _motion(link)["joint_mrad"] < 2.0


@pytest.mark.parametrize("lockstep", [True, False])
def test_the_twin_waits_for_a_late_master_only_in_lockstep(catalog, lockstep):
    """25 cycles 20 ms apart: in lockstep the plant steps once per frame (25 ms of its time);
    on the wall clock, as hardware, it runs through the gaps (0.5 s)."""
    import time

    with emulated_link("--example", "arm4_pen", "--plant", "mujoco", *(["--lockstep"] if lockstep else [])) as link:
        backend = SoemBackend(link.iface, cycle_timeout_us=SLOW_PEER_US)
        try:
            t0 = _motion(link)["plant_s"]
            for _ in range(25):
                backend.write(np.zeros(4))
                backend.advance()
                time.sleep(0.02)
            ran = _motion(link)["plant_s"] - t0
        finally:
            backend.close()
    if lockstep:  # a lost frame's retry is one more (the bound has room for a few)
        assert 0.024 <= ran <= 0.032, ran
    else:
        assert ran >= 0.45, ran


@pytest.mark.slow
def test_a_power_cycled_module_is_held_for_and_recovered(catalog):
    with _arm_over_soem(catalog) as (link, backend, rt, _):
        n = len(rt.reconfigurations)
        assert link.send("mark") == "ok" and link.send("power-cycle elbow") == "ok"
        rt.run(0.1)
        assert rt.stats.stale > 50  # its counter is missing: no torque from those cycles' data
        _until(rt, lambda: backend.read().fresh and _motion(link)["holding"] == [])
        moved = _motion(link)
        assert moved["joint_mrad"] < 2.0, moved
        assert len(rt.reconfigurations) == n  # the same bus: re-enumerated, not remodelled


def test_discovery_converges_under_frame_loss(catalog):
    """5 % loss on the 7-DOF arm (11 slaves): the right tree every time, well within the budget."""
    example = "arm7_gripper"
    truth = _truth(build_virtual_bus(load_example(example), catalog))
    with emulated_link("--example", example, "--drop", "0.05", "--seed", "3") as link:
        for _ in range(5):
            assert reconstruct(read_soem(link.iface, scan_timeout=30)).edges() == truth


@pytest.mark.slow
def test_heavy_loss_and_late_answers_give_the_right_tree_or_a_clear_error(catalog):
    """20 % loss plus answers 8 ms late: never a wrong tree; the budget is kept and named."""
    import time

    example = "arm7_gripper"
    truth = _truth(build_virtual_bus(load_example(example), catalog))
    with emulated_link("--example", example, "--drop", "0.2", "--delay", "0.05", "--delay-ms", "8", "--seed", "4") as link:
        right = 0
        for _ in range(3):
            try:
                snapshot = read_soem(link.iface, scan_timeout=30)
            except SoemError as e:  # allowed: a clear error; not allowed: a wrong tree
                assert "no two consecutive readings of the bus agreed within 30 s" in str(e)
                continue
            assert reconstruct(snapshot).edges() == truth
            right += 1
        assert right >= 1
        link.send("drop 0.9")  # frames still come back now and then: a budget error, not "no slave"
        t0 = time.monotonic()
        with pytest.raises(SoemError, match=r"within 1 s \(.*frames lost; last: .*\); raise --scan-timeout"):
            read_soem(link.iface, scan_timeout=1)
        assert time.monotonic() - t0 < 3  # the budget holds (one answer timeout past it at most)


def test_late_frames_and_wrong_counters_are_counted_not_believed(catalog):
    args = ("--example", "arm4_pen", "--plant", "mujoco", "--bad-wkc", "0.02", "--delay", "0.02", "--delay-ms", "4")
    with emulated_link(*args) as link:
        backend = SoemBackend(link.iface, cycle_timeout_us=2000)
        try:
            before = backend.read().q.copy()
            backend.write(np.zeros(4))
            roundtrip = measure_roundtrip(backend, 1000)
            assert 5 < backend.wkc_errors < 60  # ~2 % of the cycles: counted, their data not taken
            assert 5 < np.sum(roundtrip > 0.0035) < 150  # ~2 % answered 4 ms late (and a slow machine's own)
            assert np.all(np.isfinite(backend.read().q)) and not np.array_equal(backend.read().q, before)
        finally:
            backend.close()


def test_a_slave_that_never_reaches_op_is_named(catalog):
    with emulated_link("--example", "arm4_pen", "--stuck", "3") as link:
        with pytest.raises(SoemError, match=r"did not reach OP: slave 3 \(joint_elbow_l\) in SAFE-OP, AL status code 0x001B"):
            SoemBackend(link.iface)


def test_clear_errors_without_a_bus(catalog):
    with pytest.raises(SoemError, match="pwnothere0: no such network interface"):
        read_soem("pwnothere0")
    with emulated_link("--example", "arm4_pen") as link:
        link.process.kill()
        link.process.wait()
        with pytest.raises(SoemError, match="no slave answers"):
            read_soem(link.iface)


def test_discover_and_snapshot_commands_read_soem(catalog, tmp_path, capsys):
    from plugwork.app.cli import main

    with emulated_link("--example", "hub_tree") as link:
        assert main(["discover", "--bus", f"soem:{link.iface}", "--out", str(tmp_path / "soem")]) == 0
        assert main(["snapshot", "--bus", f"soem:{link.iface}"]) == 0
    assert main(["discover", "--example", "hub_tree", "--out", str(tmp_path / "virtual")]) == 0
    for f in ("robot.urdf", "robot.srdf", "robot.mjcf.xml"):
        assert (tmp_path / "soem" / "current" / f).read_bytes() == (tmp_path / "virtual" / "current" / f).read_bytes()


@pytest.mark.slow
def test_serve_over_soem(catalog):
    """`plugwork serve --bus soem:IF`: the API over a real master on CiA 402 drives; no rig to
    plug by hand."""
    from fastapi.testclient import TestClient

    from plugwork.service.api import create_app
    from plugwork.service.server import ServeOptions, host_for

    with emulated_link("--example", "arm4_cia402", "--plant", "mujoco") as link:
        host = host_for(None, f"soem:{link.iface}", catalog, ServeOptions(), {})
        app = create_app(host, "soem-token-123")  # before the loop, as `serve` does
        host.start()
        try:
            with TestClient(app, base_url="http://127.0.0.1") as client:
                auth = {"Authorization": "Bearer soem-token-123"}
                robot = client.get("/api/v1/robot", headers=auth).json()
                assert robot["dof"] == 4 and [j["serial"] for j in robot["joints"]] == [1002, 1003, 1005, 1007]
                r = client.post("/api/v1/rig/plug", json={"label": "x", "module": "hub", "parent": "base",
                                                          "connector": "branch_2"}, headers=auth)
                assert r.status_code == 404
                assert client.post("/api/v1/mode", json={"mode": "running"}, headers=auth).json() == {"mode": "running"}
                first = client.get("/api/v1/state", headers=auth).json()
                import time

                deadline = time.monotonic() + 10  # the loop runs on: 200 cycles more, at whatever pace this machine keeps
                while (s := client.get("/api/v1/state", headers=auth).json())["loop"]["cycles"] < first["loop"]["cycles"] + 200:
                    assert time.monotonic() < deadline, (first["loop"], s["loop"])
                    time.sleep(0.05)
                assert s["mode"] == "running"
                assert s["controller"]["mode"] == "qp" and len(s["q"]) == 4
                assert 0 <= s["loop"]["dc_sync_error_ns"] < 1000  # the clocks as the last poll read them
                # the medium elbows' descriptions map their switches (0x60FD): in the state, by unit serial
                assert s["drive_inputs"] == {"1005": {"digital_inputs": 0}, "1007": {"digital_inputs": 0}}
        finally:
            host.stop()
            host.rt.backend.close()


@pytest.mark.slow
def test_identify_through_soem_on_drives_with_their_own_torque_loop(catalog, tmp_path, capsys):
    """`plugwork identify --bus soem:IF` on the emulated arm whose drives compensate their own
    friction: the fit holds on held-out data, and the friction left for the master to
    compensate is a small part of the catalog's (the drives took the rest). The emulator runs
    at real-time priority, as hardware answers; with two busy loops on both cores the master's
    late cycles, and the filter's reach around its stalls, are left out of the data (measured
    on the realistic plant: residual 0.015-0.03 N m, 1.2-1.9 before)."""
    import json

    from plugwork.app.cli import main
    from plugwork.store import ModuleStore

    store = tmp_path / "modules.sqlite"
    with emulated_link("--example", "arm4_pen", "--plant", "realistic", "--drive-loop", "--realtime") as link:
        code = main(["identify", "--bus", f"soem:{link.iface}", "--duration", "8", "--store", str(store),
                     "--out", str(tmp_path / "id"), "--json"])
    if code != 0:
        # a machine that cannot hold a 1 kHz loop (no real-time priority granted, a loaded
        # host under the VM) must get the refusal that says so, never a fit from such data
        err = capsys.readouterr().err
        late = re.search(r"the last: (\d+) of (\d+) cycles more than 15 % off the period", err)
        assert code == 2 and late, err
        fraction = int(late[1]) / int(late[2])
        assert fraction > 0.2, err  # a machine that kept its period must not be refused
        pytest.skip(f"this machine did not hold the 1 kHz period ({fraction:.0%} of cycles late): identification "
                    "was refused, as it must be; the fit needs a real-time loop")
    import os

    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the command left its caller as it found it
    report = json.loads(capsys.readouterr().out)
    assert all(a * 3 <= b for a, b in zip(report["rms_after_nm"], report["rms_before_nm"])), (
        report["rms_before_nm"], report["rms_after_nm"], report["samples"])
    reading = read_assembly(load_example("arm4_pen"), catalog)
    catalog_friction = {j.name: j.coulomb for j in build_robot(reading.snapshot, catalog, mounts=reading.mounts).joints}
    for joint, f in report["friction"].items():
        assert f["coulomb"] < 0.3 * catalog_friction[joint], (joint, f)
    units = ModuleStore(store).parameters()
    assert len(units) == 7 and all(u.friction for u in units.values() if u.bodies and len(u.bodies) == 2)
