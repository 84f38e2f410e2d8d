"""The runtime: fixed-rate loop, robot API, and hot-plug end to end on the simulated rig."""

import json
import time

import numpy as np
import pytest

from plugwork.bus.backends import read_assembly
from plugwork.control import PAPER_STACK
from plugwork.examples import load_example
from plugwork.runtime import ControllerPlugin, Plugin, Runtime
from plugwork.sim import PlantConfig
from plugwork.sim.rig import VirtualRig


def start(catalog, example="arm4_pen", rig_catalog=None, out=None, plugins=()):
    rig = VirtualRig(load_example(example), rig_catalog or catalog, PlantConfig())
    control = ControllerPlugin(PAPER_STACK)
    rt = Runtime(rig, catalog, [*plugins, control], out=out).start()
    return rig, control, rt


def until_reconfigured(rt, n, limit=2.0):
    start = rt.time
    while len(rt.reconfigurations) <= n or rt.holding:
        assert rt.time - start < limit, "the runtime did not reconfigure by itself"
        rt.cycle()


def test_hot_plug_insert_and_unplug_follow_by_themselves(catalog, tmp_path):
    rig, control, rt = start(catalog, out=tmp_path)
    rt.run(0.3)
    tip_before = rig.plant.site_pose("ee_A")[:3, 3].copy()
    assert rt.robot.dof == 4 and control.controller.model.nv == 4

    rig.plug("side", "joint_straight_m", "base", "branch_2")  # nobody tells the runtime
    until_reconfigured(rt, 1)
    assert rt.robot.dof == 5 and [c.name for c in rt.api.chains] == ["A", "B"]
    assert control.controller.frames == ["ee_A", "ee_B"]
    rec = rt.reconfigurations[-1]
    assert rec.ok and (rec.dof_before, rec.dof_after) == (4, 5)
    assert set(rec.phases_ms) == {"read", "discover", "model", "collisions", "write", "reshape", "total"}
    assert sorted(p.name for p in rec.folder.iterdir()) == [
        "network.json", "robot.mjcf.xml", "robot.srdf", "robot.urdf", "snapshot.json"]

    rig.unplug("side")  # back to the 4-DOF arm
    until_reconfigured(rt, 2)
    assert rt.robot.dof == 4 and [c.name for c in rt.api.chains] == ["A"] and control.controller.model.nv == 4

    rig.insert("extra", "joint_elbow_m", "fore_link", "output")  # one more joint in the chain
    until_reconfigured(rt, 3)
    assert rt.robot.dof == 5 and control.controller.frames == ["ee_A"] and rt.api.chains[0].tip == "ee_A"
    rt.run(1.0)
    assert control.controller.status.fallbacks == 0 and not rt.holding
    versions = sorted(p.name for p in tmp_path.iterdir())
    assert versions == ["current", "v001_4dof", "v002_5dof", "v003_4dof", "v004_5dof"]
    assert (tmp_path / "current").resolve() == tmp_path / "v004_5dof"
    # the robot kept working: its tip did not fall while the modules came and went
    assert np.isfinite(rig.plant.state().q).all()
    assert rig.plant.site_pose("ee_A")[2, 3] > tip_before[2] - 0.3


def test_unknown_module_holds_and_keeps_the_old_model(catalog, extra_catalog, tmp_path):
    rig, control, rt = start(catalog, rig_catalog=extra_catalog, out=tmp_path)
    rt.run(0.2)
    files = {p: p.read_bytes() for p in (tmp_path / "v001_4dof").iterdir()}
    rig.plug("odd", "link_p3", "base", "branch_2")  # exists physically, not in plugwork's catalog
    rt.run(0.5)
    rec = rt.reconfigurations[-1]
    assert not rec.ok and "unknown module link id=3" in rec.reason and "slave 9" in rec.reason
    assert rt.holding and "cannot model the new bus" in rt.hold_reason
    assert rt.robot.dof == 4 and sorted(p.name for p in tmp_path.iterdir()) == ["current", "v001_4dof"]
    assert {p: p.read_bytes() for p in (tmp_path / "v001_4dof").iterdir()} == files
    # held: gravity compensation keeps the arm from falling, damping stops it
    rt.run(1.0)
    assert np.abs(rig.plant.state().v).max() < 0.05
    # taking the unknown module off again resumes normal control
    rig.unplug("odd")
    until_reconfigured(rt, 2)
    assert rt.reconfigurations[-1].ok and rt.robot.dof == 4


def test_holds_between_the_change_and_the_poll(catalog):
    rig, control, rt = start(catalog)
    rt.run(0.05)  # next poll at 0.2 s
    rig.insert("extra", "joint_elbow_m", "fore_link", "output")
    rt.cycle()
    assert rt.holding and rt.hold_reason == "the joints on the bus changed"
    assert rt.robot.dof == 4  # not rediscovered yet: the bus is polled at 5 Hz
    until_reconfigured(rt, 1)
    assert rt.time < 0.25


def test_plugins_run_in_order_and_see_the_new_robot(catalog):
    calls = []

    class Probe(Plugin):
        def start(self, rt):
            calls.append(("start", rt.robot.dof))

        def run(self, rt, t):
            if not calls or calls[-1][0] != "run":
                calls.append(("run", rt.robot.dof))

        def reshape(self, rt):
            calls.append(("reshape", rt.robot.dof))

    rig, control, rt = start(catalog, plugins=[Probe()])
    rt.run(0.1)
    rig.insert("extra", "joint_elbow_m", "fore_link", "output")
    until_reconfigured(rt, 1)
    rt.run(0.01)
    assert calls == [("start", 4), ("run", 4), ("reshape", 5), ("run", 5)]


def test_robot_api_is_generated_from_the_model(catalog):
    rig, control, rt = start(catalog, example="two_arms")
    api = rt.api.describe()
    assert api["dof"] == 8 and [c["name"] for c in api["chains"]] == ["A", "B"]
    assert api["end_effectors"] == {"ee_A": "pen", "ee_B": "gripper"}
    assert api["limits"]["A_m1_joint"]["effort"] == 90.0
    rt.run(0.05)
    state = rt.api.state()
    assert set(state) == set(api["joints"])
    np.testing.assert_allclose([state[j]["q"] for j in api["joints"]], rig.plant.state().q, atol=1e-4)  # one cycle old
    json.dumps(api)


def test_realtime_loop_keeps_its_period(catalog):
    rig = VirtualRig(load_example("arm4_pen"), catalog)
    rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK)], realtime=True).start()
    rt.run(0.3)
    periods = np.array(rt.stats.period_s)
    assert len(periods) == 299
    assert np.median(periods) == pytest.approx(rt.period, abs=5e-5)


class _ClonedSerial:
    """A rig whose second drive answers with the first drive's serial (a cloned EEPROM):
    the bus still shows distinct units, the joint mapping does not."""

    def __init__(self, rig):
        self.rig = rig
        self.written = []

    @property
    def serials(self):
        s = list(self.rig.serials)
        s[1] = s[0]
        return tuple(s)

    def snapshot(self):
        return self.rig.snapshot()

    def read(self):
        return self.rig.read()

    def write(self, tau, hold=None):
        self.written.append((np.array(tau, copy=True), hold))
        self.rig.write(tau, hold)

    def advance(self):
        self.rig.advance()


def test_duplicate_serials_on_the_drives_hold_the_robot(catalog):
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig())
    backend = _ClonedSerial(rig)
    control = ControllerPlugin(PAPER_STACK)
    rt = Runtime(backend, catalog, [control]).start()
    assert rt.holding and f"serial {rig.serials[0]} on drives 0, 1" in rt.hold_reason
    q0 = rig.read().q.copy()
    for _ in range(300):
        rt.cycle()
        tau, hold = backend.written[-1]
        # never a model torque while an identity is in doubt: every drive holds on its own
        assert np.all(tau == 0) and hold is not None and hold.all() and len(hold) == 4
    assert rt.holding and control.controller is not None
    assert np.abs(rig.read().q - q0).max() < 2e-3  # and the drives' own loops keep the arm where it was


def _missed(periods, period):
    """Cycles that started more than half a period late (a wake-up missed, or a cycle too long)."""
    return int(np.sum(np.asarray(periods) > 1.5 * period))


def test_a_reconfiguration_is_built_while_the_loop_cycles(catalog, monkeypatch):
    """Paced to the wall clock, the model is built in a worker while the loop keeps cycling.
    The build is made to last 30 ms, whatever the machine (the 7-DOF arm's takes 2-4 ms
    here, under two periods on a fast one). What is asserted is that the loop ran while the
    worker built (a loop that waited for the build would run none); how many cycles came
    late is printed, a wall-clock figure for the benchmark, not a test: on this 2-core
    machine it was 0-1 in most runs, 2 and 7 in two clean-clone runs."""
    import threading

    from plugwork.runtime import reconfigure
    from plugwork.runtime.priority import realtime_thread

    model_robot = reconfigure.model_robot

    def slow(*args, **kwargs):
        time.sleep(0.03)
        return model_robot(*args, **kwargs)

    monkeypatch.setattr(reconfigure, "model_robot", slow)

    rig = VirtualRig(load_example("arm7_gripper"), catalog, PlantConfig())
    change = rig.prepare("insert", "extra", "joint_elbow_m", "j6", "output")
    rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK)], realtime=True, watch_hz=20)
    seen = {}

    def loop():
        realtime_thread()  # as `plugwork run --realtime` and `plugwork serve` do (SCHED_FIFO where allowed)
        rt.start()
        rt.run(0.3)
        seen["idle"] = list(rt.stats.period_s)[50:]
        k0, n = len(rt.stats.period_s), len(rt.reconfigurations)
        change()
        seen["during_build"] = 0
        while len(rt.reconfigurations) == n or rt.holding:
            building = rt._pending is not None and not rt._pending.done()
            rt.cycle()
            seen["during_build"] += building
        rt.run(0.05)
        seen["change"] = list(rt.stats.period_s)[k0:]

    t = threading.Thread(target=loop)
    t.start()
    t.join(timeout=60)
    rt.stop()
    assert rt.robot.dof == 8 and rt.reconfigurations[-1].ok
    assert rt.reconfigurations[-1].phases_ms["model"] > 2 * 1e3 * rt.period  # the build alone would miss cycles
    assert seen["during_build"] >= 2, seen  # cycles ran while the worker built the model
    print(f"late cycles during the change: {_missed(seen['change'], rt.period)} "
          f"(the longest periods: {np.round(sorted(seen['change'])[-3:], 4).tolist()} s)")


def test_a_change_is_described_by_slave_and_port(catalog):
    from plugwork.assembly import changed
    from plugwork.topology.changes import describe_change

    arm = load_example("arm4_pen")
    before = read_assembly(arm, catalog).snapshot
    pulled = read_assembly(changed(arm, "unplug", "elbow"), catalog).snapshot  # the elbow and all behind it
    name = lambda s: catalog.by_code[s.product_code].name  # noqa: E731
    assert describe_change(before, pulled, name) == "slave 4 (link_straight, serial 1004) port 2: link down, 4 slaves gone"
    assert describe_change(pulled, before, name) == "slave 4 (link_straight, serial 1004) port 2: link up, 4 slaves more"
    assert describe_change(before, before) == "the same slaves, changed registers"


def test_a_realtime_block_leaves_the_thread_as_it_found_it():
    """Commands run in-process (tests, notebooks) must not leave their caller real-time."""
    import os
    import sys

    from plugwork.runtime.priority import SWITCH_INTERVAL_S, realtime

    policy, interval = os.sched_getscheduler(0), sys.getswitchinterval()
    with realtime() as granted:
        assert os.sched_getscheduler(0) == (os.SCHED_FIFO if granted else policy)
        assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S, abs=2e-6)
    # (the interpreter keeps the interval in whole microseconds)
    assert os.sched_getscheduler(0) == policy and sys.getswitchinterval() == pytest.approx(interval, abs=2e-6)
    with realtime(False) as granted:
        assert not granted and os.sched_getscheduler(0) == policy


def test_a_hot_plug_creates_one_pinocchio_data(catalog, tmp_path, monkeypatch):
    """The controller and every loop-thread plugin share the model's one Data: a Data grows
    as DOF³, and a hot-plug must not hold several of them."""
    import pinocchio as pin

    from plugwork.drawing import TeachPlugin
    from plugwork.service.motion import MotionPlugin

    created = []
    real = pin.Model.createData
    monkeypatch.setattr(pin.Model, "createData", lambda model: created.append(model) or real(model))
    control = ControllerPlugin(PAPER_STACK)
    teach, motion = TeachPlugin(control), MotionPlugin(control)
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig())
    rt = Runtime(rig, catalog, [teach, motion, control], out=tmp_path).start()
    teach.begin(rt)
    first = rt.robot.dynamics.model
    rig.insert("extra", "joint_elbow_m", "fore_link", "output")  # the rig makes its own (true) model too
    until_reconfigured(rt, 1)
    teach.begin(rt)
    rt.run(0.05)
    assert rt.robot.dof == 5
    assert [sum(m is mine for m in created) for mine in (first, rt.robot.dynamics.model)] == [1, 1]
    assert control.controller.data is rt.robot.dynamics.data is teach.data is motion.data
