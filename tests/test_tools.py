"""Tools that act: a gripper's actuation from its catalog entry, its fingers in MuJoCo, and
the API that opens and closes it."""

from __future__ import annotations

import time

import mujoco
import numpy as np
import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from plugwork.catalog.schema import ModuleDescription
from plugwork.examples import load_example
from plugwork.model import assembled_robot
from plugwork.model.ik import AxisIk
from plugwork.model.mjcf import finger_joints, write_mjcf
from plugwork.service.api import create_app
from plugwork.service.host import RobotHost
from plugwork.sim import PlantConfig
from plugwork.sim.rig import VirtualRig
from plugwork.sim.tools import SimObject
from test_service import wait_event

TOKEN = "tools-token-42"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
CUBE = 0.04  # m: the object's side
OBJECT_AT = np.array([0.5, 0.0, CUBE / 2])  # on the table, in front of the arm


def gripper_entry(catalog) -> dict:
    return next(d for d in catalog.by_code.values() if d.name == "gripper").model_dump(mode="json")


def test_an_actuation_is_checked_where_it_is_written(catalog):
    """Only an end effector acts; a width needs a REAL; the input matches the output."""
    entry = gripper_entry(catalog)
    ModuleDescription.model_validate(entry)
    bad = {**entry, "actuation": {**entry["actuation"], "output": {"object": 0x7000, "subindex": 1, "bits": 1}}}
    with pytest.raises(ValidationError, match="a width is a REAL"):
        ModuleDescription.model_validate(bad)
    pneumatic = {**entry, "actuation": {**entry["actuation"], "command": "open_close",
                                        "output": {"object": 0x7000, "subindex": 1, "bits": 1}}}
    with pytest.raises(ValidationError, match="input: 32 bits where the output has 1"):
        ModuleDescription.model_validate(pneumatic)
    joint = next(d for d in catalog.by_code.values() if d.name == "joint_straight_m").model_dump(mode="json")
    with pytest.raises(ValidationError, match="only an end_effector acts"):
        ModuleDescription.model_validate({**joint, "actuation": entry["actuation"]})


def test_the_fingers_are_in_the_mjcf_and_the_gripper_weighs_what_the_model_says(catalog):
    """The MJCF has the gripper's two finger joints on force-limited position loops; the
    fingers' mass comes out of the gripper's body, so the robot weighs what its model says."""
    robot = assembled_robot(load_example("arm7_gripper"), catalog)
    m = mujoco.MjModel.from_xml_string(write_mjcf(robot.bodies))
    tool = robot.chains[0].tool
    a = robot.chains[0].actuation
    for name in finger_joints(tool):
        j = m.joint(name)
        assert j.type[0] == mujoco.mjtJoint.mjJNT_SLIDE and np.allclose(j.range, [0, a.stroke / 2])
        assert np.allclose(m.actuator(name).forcerange, [-a.force, a.force])
    assert m.body_subtreemass[0] == pytest.approx(sum(b.mass for b in robot.bodies.bodies), rel=1e-9)


def test_a_gripper_closes_on_nothing_to_zero_and_holds_nothing(catalog):
    """Closing on air: the fingers meet, at the drive's speed, and it says it holds nothing."""
    rig = VirtualRig(load_example("arm7_gripper"), catalog, PlantConfig())
    serial = rig.robot.chains[0].tool_serial
    assert rig.tools()[serial].width == pytest.approx(0.085, abs=1e-4)
    rig.actuate(serial, 0.0)
    for _ in range(500):  # 0.5 s: at 50 mm/s each finger is not there yet
        rig.advance()
    r = rig.tools()[serial]
    assert r.moving and 0.03 < r.width < 0.04
    for _ in range(1000):
        rig.advance()
    r = rig.tools()[serial]
    assert not r.moving and not r.holding and r.width < 1e-4
    with pytest.raises(Exception, match="no tool with fingers"):
        rig.actuate(4242, 0.0)


@pytest.mark.slow
def test_the_gripper_picks_up_a_box_from_the_api_and_lets_it_go(catalog):
    """arm7_gripper on the realistic plant, a 40 mm box on the table: the arm goes over it and
    down, POST /tool close holds it (width about the box's, holding), the arm lifts and the
    box comes up with it, open lets it fall back on the table. A pen does not act."""
    rig = VirtualRig(load_example("arm7_gripper"), catalog,
                     PlantConfig(objects=(SimObject(size=(CUBE,) * 3, position=tuple(OBJECT_AT)),)))
    h = RobotHost(rig, catalog, rig=rig).start()
    try:
        with TestClient(create_app(h, TOKEN), base_url="http://127.0.0.1") as c:
            def post(path, body, status=200):
                r = c.post(path, json=body, headers=AUTH)
                assert r.status_code == status, r.text
                return r.json()

            def reach(z, duration):
                seq = h.events[-1]["seq"]
                post("/api/v1/reference", {"frame": "ee_A", "position": [OBJECT_AT[0], 0, z], "axis": [0, 0, -1],
                                           "duration": duration})
                report = wait_event(h, "arrived", seq, timeout=30)
                assert report["arrived"], report["message"]

            state = c.get("/api/v1/state", headers=AUTH).json()
            assert state["tools"]["ee_A"] == {"width": pytest.approx(0.085, abs=1e-4), "command": 0.085,
                                              "holding": False, "moving": False}
            post("/api/v1/mode", {"mode": "running"})
            robot = h.rt.robot
            above = AxisIk(robot, "ee_A").solve(robot.q_home, OBJECT_AT + [0, 0, 0.12], np.array([0, 0, -1.0]))
            assert above.ok
            seq = h.events[-1]["seq"]
            post("/api/v1/pose", {"q": above.q.tolist(), "duration": 2.5})
            assert wait_event(h, "arrived", seq, timeout=30)["arrived"]
            reach(OBJECT_AT[2] + 0.015, 2.0)  # the TCP 15 mm above the box's centre: the pads around it
            assert np.linalg.norm(rig.plant.body_position("object") - OBJECT_AT) < 0.002  # not knocked

            grip = post("/api/v1/tool", {"command": "close"})
            assert grip["frame"] == "ee_A" and grip["kind"] == "gripper" and grip["holding"] and not grip["moving"]
            assert CUBE - 0.004 < grip["width"] < CUBE + 0.001, grip  # the pads press in a little, no more
            assert c.get("/api/v1/state", headers=AUTH).json()["tools"]["ee_A"]["holding"]
            reach(OBJECT_AT[2] + 0.015 + 0.15, 2.0)
            lifted = rig.plant.body_position("object")
            assert lifted[2] > OBJECT_AT[2] + 0.13, lifted  # it came up with the fingers
            assert post("/api/v1/tool", {"command": "close"})["holding"]  # still in hand

            let_go = post("/api/v1/tool", {"command": "open"})
            assert not let_go["holding"] and let_go["width"] == pytest.approx(0.085, abs=1e-3)
            time.sleep(0.5)
            assert abs(rig.plant.body_position("object")[2] - OBJECT_AT[2]) < 0.003  # back on the table
            said = [e["message"] for e in h.events if e["event"] == "tool"]
            assert said[0].startswith("tool ee_A: close, holding something 3") and "open, at 85.0 mm" in said[-1], said

            assert "width within 0..0.085 m" in post("/api/v1/tool", {"command": 0.2}, 422)["detail"]
            assert "is not a chain tip" in post("/api/v1/tool", {"frame": "ee_Q", "command": "open"}, 422)["detail"]
    finally:
        h.stop()


def test_a_pen_does_not_act_and_says_so(catalog):
    """A tool whose catalog entry declares no actuation is refused, naming the tip."""
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(profile="ideal"))
    h = RobotHost(rig, catalog, rig=rig).start()
    try:
        with TestClient(create_app(h, TOKEN), base_url="http://127.0.0.1") as c:
            r = c.post("/api/v1/tool", json={"command": "close"}, headers=AUTH)
            assert r.status_code == 409 and "ee_A: its pen does not act" in r.json()["detail"]
            assert c.get("/api/v1/state", headers=AUTH).json()["tools"] == {}
    finally:
        h.stop()
