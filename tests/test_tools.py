"""Tools that act: a gripper's actuation from its catalog entry, its fingers in MuJoCo, and
the API that opens and closes it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from plugwork.catalog.schema import ModuleDescription
from plugwork.examples import load_example
from plugwork.model import assembled_robot
from plugwork.model.mjcf import finger_joints, write_mjcf
from plugwork.service.api import create_app
from plugwork.service.host import RobotHost
from plugwork.sim import PlantConfig
from plugwork.sim.rig import VirtualRig

TOKEN = "tools-token-42"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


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


def test_the_api_closes_and_opens_the_gripper_and_says_what_it_holds(catalog):
    """POST /tool on arm7_gripper (held: a tool acts in any mode but a fault): close answers
    once the fingers have stopped, here on nothing (0 mm, holding nothing), /state and the
    event say so; a width goes where it is told; a width beyond the stroke and an unknown tip
    are refused, naming what is allowed. (Picking a box up: the browser test.)"""
    rig = VirtualRig(load_example("arm7_gripper"), catalog, PlantConfig(profile="ideal"))
    h = RobotHost(rig, catalog, rig=rig).start()
    try:
        with TestClient(create_app(h, TOKEN), base_url="http://127.0.0.1") as c:
            def post(body, status=200):
                r = c.post("/api/v1/tool", json=body, headers=AUTH)
                assert r.status_code == status, r.text
                return r.json()

            state = c.get("/api/v1/state", headers=AUTH).json()
            assert state["mode"] == "held" and state["tools"]["ee_A"] == {
                "width": pytest.approx(0.085, abs=1e-4), "command": 0.085, "holding": False, "moving": False}
            closed = post({"command": "close"})
            assert closed["frame"] == "ee_A" and closed["kind"] == "gripper" and closed["serial"] == rig.robot.chains[0].tool_serial
            assert closed["width"] < 1e-4 and not closed["holding"] and not closed["moving"], closed
            assert c.get("/api/v1/state", headers=AUTH).json()["tools"]["ee_A"]["command"] == 0.0
            assert post({"frame": "ee_A", "command": 0.03})["width"] == pytest.approx(0.03, abs=5e-4)
            said = [e["message"] for e in h.events if e["event"] == "tool"]
            assert said == ["tool ee_A: close, at 0.0 mm", "tool ee_A: 30.0 mm, at 30.0 mm"], said
            assert "width within 0..0.085 m" in post({"command": 0.2}, 422)["detail"]
            assert "is not a chain tip" in post({"frame": "ee_Q", "command": "open"}, 422)["detail"]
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


def test_a_gripper_on_the_bus_opens_from_the_first_cycle_and_closes_through_its_process_data(catalog):
    """arm7_gripper's ring emulated behind SOEM: the master knows from the catalog that slave
    11 is a gripper, writes "open" (85 mm) into its 0x7000:01 from the first cycle (a fresh
    image's zeros would close it), and a width it is told goes out in the process data; the
    emulated gripper's fingers follow and its 0x6000:01 brings the width back."""
    from plugwork.app.netns import EMULATOR_RET_US, emulated_link, skip_reason
    from plugwork.bus.master.soem import SoemBackend, catalog_backend, frame_patience

    if skip_reason():
        pytest.skip(skip_reason())
    serial = assembled_robot(load_example("arm7_gripper"), catalog).chains[0].tool_serial
    with emulated_link("--example", "arm7_gripper", "--plant", "mujoco", "--lockstep") as link, \
            frame_patience(EMULATOR_RET_US):
        backend = catalog_backend(link.iface, catalog, cycle_timeout_us=20_000)
        try:
            def cycles(n: int):
                for _ in range(n):
                    backend.write(np.zeros(len(backend.drives)), np.ones(len(backend.drives), dtype=bool))
                    backend.advance()
                return backend.tools()[serial]

            assert len(backend.drives) == 7 and set(backend.tools()) == {serial}
            r = cycles(300)
            assert r.width == pytest.approx(0.085, abs=1e-4) and not r.moving  # open, as it powered up
            backend.actuate(serial, 0.0)
            r = cycles(1500)  # 42.5 mm a finger at 50 mm/s: 0.85 s
            assert r.command == 0.0 and r.width < 1e-4 and not r.moving and not r.holding, r
            backend.actuate(serial, 0.04)
            r = cycles(1000)
            assert r.width == pytest.approx(0.04, abs=5e-4) and not r.moving, r
            with pytest.raises(Exception, match="no tool on this bus"):
                backend.actuate(1002, 0.0)
        finally:
            backend.close()
        blind = SoemBackend(link.iface, cycle_timeout_us=20_000)  # no catalog: it knows no tool
        try:
            assert blind.tools() == {}
            with pytest.raises(Exception, match=f"unit {serial} is no tool on this bus"):
                blind.actuate(serial, 0.0)
        finally:
            blind.close()


@pytest.mark.parametrize("value, said", [("0.5", "expected 2 or 3 comma-separated numbers"),
                                         ("0.5,0,2", "a side within 0.005..0.5 m"),
                                         ("0.5,nan", "every value must be a finite number")])
def test_serve_refuses_a_malformed_object_naming_the_option(capsys, value, said):
    """`serve --object X,Y[,SIDE]`: a mistake is exit 2 naming --object, before anything starts."""
    from plugwork.app.cli import main

    code = main(["serve", "--object", value])
    err = capsys.readouterr().err
    assert code == 2 and "--object" in err and said in err, err
