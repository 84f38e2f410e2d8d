"""Module libraries of other tools (Timor's JSON, CONCERT's modular_hhcm YAML) as catalog
files: a robot built from them has the sources' masses, inertias, joint axes and limits, and
what the sources cannot say is asked for by file and field."""

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from plugwork.app.cli import main
from plugwork.bus.assembly import Assembly, Mounted
from plugwork.bus.backends import read_assembly
from plugwork.catalog import load_catalog
from plugwork.model import build_robot
from plugwork.spatial import transform

DATA = Path(__file__).parent / "data" / "import"
FLIP = np.diag([1.0, -1.0, -1.0, 1.0])  # Timor: mated connectors face each other, π about X


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    out = tmp_path_factory.mktemp("imported")
    mapping = str(DATA / "mapping.yaml")
    assert main(["catalog", "import", "--format", "timor", str(DATA / "timor_modules.json"), "--mapping", mapping,
                 "--out", str(out)]) == 0
    assert main(["catalog", "import", "--format", "concert", str(DATA / "concert_joint.yaml"),
                 str(DATA / "concert_link.yaml"), "--mapping", mapping, "--out", str(out)]) == 0
    return out


def _robot(folder):
    catalog = load_catalog([folder])
    arm = Assembly(name="imported", modules=(
        Mounted(name="base", module="base_single"),
        Mounted(name="tj", module="timor_joint", parent="base", connector="branch_1"),
        Mounted(name="link", module="concert_link", parent="tj", connector="tj1_out"),
        Mounted(name="cj", module="concert_joint", parent="link", connector="output"),
        Mounted(name="pen", module="pen_tool", parent="cj", connector="output"),
    ))
    return build_robot(read_assembly(arm, catalog).snapshot, catalog), catalog


def _frame(robot, name, q):
    model, data = robot.dynamics.model, robot.dynamics.model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(name)].homogeneous


def _rz(a):
    return transform((0, 0, 0), (0, 0, a))


def test_a_robot_of_imported_modules_has_the_sources_values(imported):
    robot, catalog = _robot(imported)
    assert robot.dof == 2 and [c.tip for c in robot.chains] == ["ee_A"]
    timor = json.loads((DATA / "timor_modules.json").read_text())[0]
    concert = yaml.safe_load((DATA / "concert_joint.yaml").read_text())
    link = yaml.safe_load((DATA / "concert_link.yaml").read_text())
    masses = {b.name: b.mass for b in robot.bodies.bodies}
    assert [masses[n] for n in ("A_m1_proximal", "A_m1_distal", "A_m2_body", "A_m3_proximal", "A_m3_distal")] == \
           [1.9, 0.9, 1.1, 2.2, 0.8]
    tj, cj = robot.joints
    lim = timor["joints"][0]["limits"]
    assert (tj.lower, tj.upper, tj.effort, tj.velocity, tj.acceleration) == (-2.5, 2.5, 80.0, 3.0, 10.0)
    assert (tj.viscous, tj.coulomb) == (0.7, 0.5) and tj.armature == pytest.approx(1.2e-05 * 100.0**2)
    act = concert["actuator_data"]
    assert (cj.lower, cj.upper, cj.effort, cj.velocity, cj.acceleration) == (-2.0, 2.0, 120.0, 2.5, 8.0)  # acceleration: the mapping's
    assert catalog.by_name("concert_joint").joint.gear_ratio == act["gear_ratio"] and lim["peakTorque"] == 80.0

    # the sources' own frame composition, at a pose, against the robot's kinematics
    q = np.array([0.4, -0.7])
    base_out = _frame(robot, "A_m1_proximal", np.zeros(2))  # where the base's connector puts the Timor module's input
    j = timor["joints"][0]
    T = lambda m: np.asarray(m, float)  # noqa: E731
    in_pose = T(timor["bodies"][0]["connectors"][0]["pose"])
    proximal = base_out @ np.linalg.inv(in_pose @ FLIP)  # Timor's proximal body frame in the world
    joint = proximal @ T(j["poseParent"]) @ _rz(q[0])
    distal = joint @ T(j["poseChild"])
    np.testing.assert_allclose(_frame(robot, "A_m1_distal", q)[:3, 2], joint[:3, 2], atol=1e-12)  # the joint axis
    com = distal @ np.r_[timor["bodies"][1]["r_com"], 1.0]
    body = next(b for b in robot.bodies.bodies if b.name == "A_m1_distal")  # the Timor joint's distal body alone
    np.testing.assert_allclose(_frame(robot, "A_m1_distal", q) @ np.r_[body.com, 1.0], com, atol=1e-12)
    R = distal[:3, :3]
    np.testing.assert_allclose(_frame(robot, "A_m1_distal", q)[:3, :3] @ body.inertia @ _frame(robot, "A_m1_distal", q)[:3, :3].T,
                               R @ np.asarray(timor["bodies"][1]["inertia"]) @ R.T, atol=1e-15)
    link_in = distal @ T(timor["bodies"][1]["connectors"][0]["pose"])  # plugwork: a child's input is the output frame
    np.testing.assert_allclose(_frame(robot, "A_m2_body", q), link_in, atol=1e-12)
    cj_in = link_in @ transform(*[[link["kinematics"]["link"][k] for k in ks] for ks in (("x", "y", "z"), ("roll", "pitch", "yaw"))])
    np.testing.assert_allclose(_frame(robot, "A_m3_proximal", q), cj_in, atol=1e-12)
    px = concert["kinematics"]["joint"]["proximal"]
    cj_joint = cj_in @ transform([px["x"], px["y"], px["z"]], [px["roll"], px["pitch"], px["yaw"]]) @ _rz(q[1])
    np.testing.assert_allclose(_frame(robot, "A_m3_distal", q), cj_joint, atol=1e-12)  # body_2 in the joint frame
    c2 = concert["dynamics"]["body_2"]["CoM"]
    body2 = next(b for b in robot.bodies.bodies if b.name == "A_m3_distal")
    np.testing.assert_allclose(body2.com, [c2["x"], c2["y"], c2["z"]])


def test_what_the_sources_cannot_say_is_asked_for_by_file_and_field(capsys, tmp_path):
    out = tmp_path / "out"
    code = main(["catalog", "import", "--format", "concert", str(DATA / "concert_joint.yaml"), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    where = f"{DATA / 'concert_joint.yaml'}"
    for expected in (f"{where}: identifier: the source has no product identity",
                     f"{where}: escs: the source describes no ESC wiring",
                     f"{where}: joint.limits.acceleration: none in the source",
                     f"{where}: size: 'big' has no plugwork size"):
        assert expected in err, err
    assert not out.exists() or not any(out.iterdir())  # nothing half-written
    bad = tmp_path / "bad.json"
    module = json.loads((DATA / "timor_modules.json").read_text())[0]
    module["bodies"][0]["connectors"][0]["gender"] = "h"
    bad.write_text(json.dumps([module]))
    code = main(["catalog", "import", "--format", "timor", str(bad), "--mapping", str(DATA / "mapping.yaml"), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and f"{bad}: module 0: body proximal: connector tj1_in: gender: hermaphroditic has no counterpart" in err


def test_concert_json_modules_keep_their_frames(tmp_path):
    """CONCERT's JSON layout (Header, Bodies, Joints): the input connector is the module frame."""
    out = tmp_path / "cat"
    assert main(["catalog", "import", "--format", "concert", str(DATA / "concert_yaw.json"), "--mapping",
                 str(DATA / "mapping.yaml"), "--out", str(out)]) == 0
    catalog = load_catalog([out])
    arm = Assembly(name="yaw", modules=(Mounted(name="base", module="base_single"),
                                        Mounted(name="yaw", module="concert_yaw", parent="base", connector="branch_1"),
                                        Mounted(name="pen", module="pen_tool", parent="yaw", connector="1_output")))
    robot = build_robot(read_assembly(arm, catalog).snapshot, catalog)
    source = json.loads((DATA / "concert_yaw.json").read_text())
    (joint,), bodies = source["Joints"], source["Bodies"]
    j = robot.joints[0]
    assert (j.lower, j.upper, j.effort, j.velocity, j.acceleration, j.viscous) == (-3.0, 3.0, 314.0, 6.6, 6.0, 1.0)
    q = np.array([0.9])
    distal = _frame(robot, "A_m1_proximal", q) @ np.asarray(joint["pose_parent"]) @ _rz(q[0]) @ np.asarray(joint["pose_child"])
    np.testing.assert_allclose(_frame(robot, "A_m1_distal", q), distal, atol=1e-12)
    body = {b.part: b for b in robot.bodies.bodies if b.module == "A_m1"}
    assert (body["proximal"].mass, body["distal"].mass) == (bodies[0]["mass"], bodies[1]["mass"])
    np.testing.assert_allclose(body["proximal"].com, bodies[0]["r_com"])
    np.testing.assert_allclose(body["distal"].inertia, bodies[1]["inertia"], atol=1e-18)


def test_two_modules_of_one_name_are_refused(capsys, tmp_path):
    """Two files that would both write timor_joint.yaml: an error, not one silently kept."""
    copy = tmp_path / "again.json"
    copy.write_text((DATA / "timor_modules.json").read_text())
    out = tmp_path / "out"
    code = main(["catalog", "import", "--format", "timor", str(DATA / "timor_modules.json"), str(copy),
                 "--mapping", str(DATA / "mapping.yaml"), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "two imported modules would have the same name: ['timor_joint']" in err, err
    assert not out.exists() or not any(out.iterdir())
