"""The written files read right in the tools people load them in: urdfdom's check_urdf,
yourdfpy, PyBullet, MuJoCo and Pinocchio (with the SRDF's rotor parameters), names with
markup and non-ASCII letters included."""

import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pybullet
import pytest
import yourdfpy

from conftest import EXAMPLES, snapshot_of
from plugwork.model import build_robot

STRANGE = 'r&d <"ünïcode"> \'arm\''


def _written(robot, folder):
    for name, text in robot.files().items():
        (folder / name).write_text(text, encoding="utf-8")
    return folder / "robot.urdf", folder / "robot.srdf", folder / "robot.mjcf.xml"


def _check_urdf() -> str:
    """urdfdom's checker: installed with Pinocchio (cmeel-urdfdom) beside this Python, or Debian's."""
    beside = Path(sys.executable).parent / "check_urdf"
    found = str(beside) if beside.is_file() else shutil.which("check_urdf")
    assert found, "urdfdom's check_urdf is missing (pip install pin, or apt install liburdfdom-tools)"
    return found


def _pinocchio(urdf, srdf):
    """What a Pinocchio user gets from the two files: the URDF, then the SRDF's rotors."""
    model = pin.buildModelFromUrdf(str(urdf))
    assert pin.loadRotorParameters(model, str(srdf), False)
    return model


def _poses(robot, count, seed):
    rng = np.random.default_rng(seed)
    lower, upper = np.array([j.lower for j in robot.joints]), np.array([j.upper for j in robot.joints])
    return [rng.uniform(lower, upper) for _ in range(count)]


@pytest.fixture(scope="module")
def bullet():
    client = pybullet.connect(pybullet.DIRECT)
    pybullet.setGravity(0, 0, -9.81, physicsClientId=client)
    yield client
    pybullet.disconnect(client)


@pytest.mark.parametrize("name", EXAMPLES)
def test_every_tool_loads_the_files_and_gets_pinocchios_dynamics(catalog, tmp_path, bullet, name):
    robot = build_robot(snapshot_of(name, catalog), catalog, name=STRANGE)
    urdf, srdf, mjcf = _written(robot, tmp_path)
    joints = [j.name for j in robot.joints]
    model = _pinocchio(urdf, srdf)
    assert model.name == STRANGE and list(model.names[1:]) == joints
    np.testing.assert_allclose(model.armature, [j.armature for j in robot.joints], rtol=1e-12)  # through the SRDF
    data = model.createData()

    out = subprocess.run([_check_urdf(), str(urdf)], capture_output=True, text=True)
    assert out.returncode == 0 and f"robot name is: {STRANGE}" in out.stdout, out.stdout + out.stderr
    assert yourdfpy.URDF.load(str(urdf), load_meshes=False).validate()

    body = pybullet.loadURDF(str(urdf), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                             physicsClientId=bullet)
    infos = [pybullet.getJointInfo(body, i, physicsClientId=bullet) for i in range(pybullet.getNumJoints(body, bullet))]
    moving = [info[1].decode() for info in infos if info[2] != pybullet.JOINT_FIXED]
    assert sorted(moving) == sorted(joints)
    to_bullet = [joints.index(n) for n in moving]

    mj = mujoco.MjModel.from_xml_path(str(mjcf))
    mj_data = mujoco.MjData(mj)
    qadr = [mj.jnt_qposadr[mj.joint(n).id] for n in joints]
    vadr = [mj.jnt_dofadr[mj.joint(n).id] for n in joints]

    for q in _poses(robot, 4, 11):
        g = pin.computeGeneralizedGravity(model, data, q)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # armature included
        qb = [float(q[i]) for i in to_bullet]
        zeros = [0.0] * len(qb)
        tau_b = np.array(pybullet.calculateInverseDynamics(body, qb, zeros, zeros, physicsClientId=bullet))
        np.testing.assert_allclose(tau_b, g[to_bullet], rtol=0, atol=1e-6, err_msg="PyBullet gravity")
        M_b = np.array(pybullet.calculateMassMatrix(body, qb, physicsClientId=bullet))  # URDF: no rotor inertia
        np.testing.assert_allclose(M_b + np.diag(model.armature[to_bullet]), M[np.ix_(to_bullet, to_bullet)],
                                   rtol=0, atol=1e-6, err_msg="PyBullet mass matrix")
        mj_data.qpos[:] = 0
        mj_data.qpos[qadr] = q
        mj_data.qvel[:] = 0
        mujoco.mj_forward(mj, mj_data)
        np.testing.assert_allclose(mj_data.qfrc_bias[vadr], g, rtol=0, atol=1e-6, err_msg="MuJoCo gravity")
        M_mj = np.zeros((mj.nv, mj.nv))
        mujoco.mj_fullM(mj, mj_data, M_mj)
        np.testing.assert_allclose(M_mj[np.ix_(vadr, vadr)], M, rtol=0, atol=1e-6, err_msg="MuJoCo mass matrix")


def test_mujoco_opens_the_robot_lit_on_a_floor_at_home(robots):
    for name, robot in robots.items():
        m = mujoco.MjModel.from_xml_string(robot.files()["robot.mjcf.xml"])
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        q = [d.qpos[m.jnt_qposadr[m.joint(j.name).id]] for j in robot.joints]
        np.testing.assert_allclose(q, robot.q_home, err_msg=name)
        assert m.nlight >= 1 and m.vis.headlight.ambient.sum() > 0
        floor = m.geom("floor")
        assert m.geom_type[floor.id] == mujoco.mjtGeom.mjGEOM_PLANE
        assert m.geom_contype[floor.id] == 0 and m.geom_conaffinity[floor.id] == 0  # drawn, never touched


def test_the_files_are_the_same_bytes_for_the_same_robot(catalog):
    for name in EXAMPLES:
        a = build_robot(snapshot_of(name, catalog), catalog, name=STRANGE).files()
        b = build_robot(snapshot_of(name, catalog), catalog, name=STRANGE).files()
        assert a == b
        assert "&amp;" in a["robot.urdf"] and "&lt;" in a["robot.srdf"] and "ünïcode" in a["robot.mjcf.xml"]


def test_ros2_control_block_and_moveit_limits_name_exactly_the_joints(capsys, tmp_path):
    import xml.etree.ElementTree as ET

    import yaml

    from plugwork.app.cli import main

    assert main(["discover", "--example", "two_arms", "--out", str(tmp_path), "--ros2-control",
                 "--hardware-plugin", "my_pkg/MySystem"]) == 0
    folder = tmp_path / "current"
    urdf = folder / "robot.urdf"
    model = pin.buildModelFromUrdf(str(urdf))  # urdfdom and Pinocchio read past the block
    joints = list(model.names[1:])
    block = ET.parse(urdf).getroot().find("ros2_control")
    assert block.find("hardware/plugin").text == "my_pkg/MySystem"
    assert [j.get("name") for j in block.findall("joint")] == joints
    for j in block.findall("joint"):
        assert [c.get("name") for c in j.findall("command_interface")] == ["effort"]
        assert [s.get("name") for s in j.findall("state_interface")] == ["position", "velocity", "effort"]
        limit = float(j.find("command_interface/param[@name='max']").text)
        assert limit == model.effortLimit[model.joints[model.getJointId(j.get("name"))].idx_v]
    limits = yaml.safe_load((folder / "joint_limits.yaml").read_text())["joint_limits"]
    assert list(limits) == joints
    for name, lim in limits.items():
        jid = model.getJointId(name)
        assert (lim["min_position"], lim["max_position"]) == (model.lowerPositionLimit[jid - 1], model.upperPositionLimit[jid - 1])
        assert lim["has_velocity_limits"] and lim["max_velocity"] == model.velocityLimit[jid - 1]
    assert subprocess.run([_check_urdf(), str(urdf)], capture_output=True).returncode == 0


def test_serial_joint_names_follow_the_unit(catalog):
    """With joint_names="serial" a joint is named by its unit: the same unit moved to another
    place in the tree keeps its name (the depth-based default renames it)."""
    from plugwork.assembly import changed

    from plugwork.bus.backends import read_assembly
    from plugwork.examples import load_example

    arm = load_example("arm4_pen")
    moved = changed(changed(arm, "insert", "extra", "joint_elbow_m", "fore_link", "output"),
                    "plug", "side", "joint_straight_m", "base", "branch_2")
    before = build_robot(read_assembly(arm, catalog).snapshot, catalog, joint_names="serial")
    after = build_robot(read_assembly(moved, catalog).snapshot, catalog, joint_names="serial")
    assert all(j.name == f"joint_{j.serial}" for j in after.joints)
    kept = {j.serial: j.name for j in before.joints}
    assert {j.serial: j.name for j in after.joints if j.serial in kept} == kept
    depth = build_robot(read_assembly(moved, catalog).snapshot, catalog)
    assert [j.serial for j in depth.joints] == [j.serial for j in after.joints]


def _never_pairs(robot, cache):
    from plugwork.model.collisions import collision_matrix

    return collision_matrix(robot.bodies, robot.q_home, cache=cache)


@pytest.mark.parametrize("name", ["arm7_gripper", "two_arms"])
def test_never_colliding_pairs_do_not_collide_on_fresh_poses(robots, tmp_path, name):
    """What the sampled matrix says never collides does not, on 500 other random poses."""
    robot = robots[name]
    matrix = _never_pairs(robot, tmp_path)
    never = {frozenset(p[:2]) for p in matrix if p[2] == "Never"}
    adjacent = {frozenset((e.parent, e.child)) for e in robot.bodies.edges}
    assert len(never) >= 29 and {frozenset(p[:2]) for p in matrix if p[2] == "Adjacent"} == adjacent
    model = pin.buildModelFromXML(robot.urdf)
    geometry = pin.buildGeomFromUrdfString(model, robot.urdf, pin.GeometryType.COLLISION)
    link = [model.frames[g.parentFrame].name for g in geometry.geometryObjects]
    for i in range(geometry.ngeoms):
        for j in range(i + 1, geometry.ngeoms):
            if frozenset((link[i], link[j])) in never:
                geometry.addCollisionPair(pin.CollisionPair(i, j))
    data, gdata = model.createData(), pin.GeometryData(geometry)
    for q in _poses(robot, 500, 12345):
        pin.computeCollisions(model, data, geometry, gdata, q, False)
        hit = [k for k, r in enumerate(gdata.collisionResults) if r.isCollision()]
        assert not hit, [(link[geometry.collisionPairs[k].first], link[geometry.collisionPairs[k].second]) for k in hit]


def test_the_matrix_is_deterministic_and_cached_by_configuration(robots, tmp_path, monkeypatch):
    import plugwork.model.collisions as collisions

    robot = robots["arm5_pen"]
    first = _never_pairs(robot, tmp_path / "a")
    assert _pairs_of(robot.srdf) == set(first)  # what the SRDF carries
    assert _never_pairs(robot, tmp_path / "b") == first  # sampled again, elsewhere: the same pairs
    monkeypatch.setattr(collisions, "_sampled", lambda *a: pytest.fail("sampled a configuration seen before"))
    assert _never_pairs(robot, tmp_path / "a") == first
    other = robots["arm4_pen"]
    with pytest.raises(pytest.fail.Exception):
        _never_pairs(other, tmp_path / "a")  # a new configuration is sampled


def _pairs_of(srdf):
    import xml.etree.ElementTree as ET

    return {(d.get("link1"), d.get("link2"), d.get("reason")) for d in ET.fromstring(srdf).findall("disable_collisions")}
