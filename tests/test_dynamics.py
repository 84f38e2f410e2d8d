"""Dynamics of the generated models: Pinocchio vs MuJoCo, closed forms, merged bodies."""

import math

import numpy as np
import pytest
import yaml

from conftest import EXAMPLES
from mj import MjProbe
from plugwork.assembly import parse_assembly
from plugwork.bus.backends import read_assembly
from plugwork.catalog import load_catalog
from plugwork.model import build_robot

TOL = 1e-9


def _random_state(robot, rng):
    lo = np.array([j.lower for j in robot.joints])
    hi = np.array([j.upper for j in robot.joints])
    q = rng.uniform(lo, hi)
    return q, rng.uniform(-2, 2, robot.dof), rng.uniform(-5, 5, robot.dof), rng.uniform(-40, 40, robot.dof)


@pytest.mark.parametrize("name", EXAMPLES)
def test_pinocchio_and_mujoco_agree(robots, name):
    robot = robots[name]
    dyn = robot.dynamics
    probe = MjProbe(robot.urdf, dyn.joint_names, [j.armature for j in robot.joints])
    rng = np.random.default_rng(7)
    for _ in range(10):
        q, v, a, tau = _random_state(robot, rng)
        probe.set(q, v)
        np.testing.assert_allclose(dyn.crba(q), probe.mass_matrix(), atol=TOL, rtol=0)
        np.testing.assert_allclose(dyn.nonlinear_effects(q, v), probe.bias(), atol=TOL, rtol=0)
        for chain in robot.chains:
            fid = dyn.frame_id(chain.tip)
            np.testing.assert_allclose(dyn.frame_pose(fid, q), probe.pose(chain.tip), atol=TOL, rtol=0)
            np.testing.assert_allclose(dyn.frame_jacobian(fid, q), probe.jacobian(chain.tip), atol=TOL, rtol=0)
        np.testing.assert_allclose(dyn.rnea(q, v, a), probe.inverse(q, v, a), atol=TOL, rtol=0)
        np.testing.assert_allclose(dyn.aba(q, v, tau), probe.forward(q, v, tau), atol=1e-8, rtol=1e-9)


@pytest.mark.parametrize("name", EXAMPLES)
def test_total_mass_is_the_sum_of_catalog_bodies(robots, catalog, name):
    robot = robots[name]
    expected = sum(b.mass for m in robot.modules.modules for b in m.description.bodies)
    assert robot.dynamics.total_mass() == pytest.approx(expected, abs=1e-12)
    assert robot.mass == pytest.approx(expected, abs=1e-12)


# --- a planar two-link arm in closed form --------------------------------------------------

H = math.pi / 2
M1, C1, L1, I1 = 2.0, 0.15, 0.4, 0.012  # distal body of joint 1 (link 1)
MP, IP = 0.7, 0.003  # proximal body of joint 2, centred on joint 2
M2, C2, I2 = 1.1, 0.2, 0.008  # distal body of joint 2 (link 2)
G = 9.81


def _pivot(name, ident, m, c, l, izz):
    return {
        "identifier": {"type": "joint", "id": ident, "size": "medium", "revision": 1},
        "name": name, "kind": "joint",
        "escs": [{"implemented": [0, 1], "ports": {0: "input", 1: "output"}}],
        "connectors": [{"name": "input", "gender": "female", "body": "proximal"},
                       {"name": "output", "gender": "male", "body": "distal", "pose": {"xyz": [0, -l, 0], "rpy": [H, 0, 0]}}],
        "bodies": [{"name": "proximal", "mass": MP, "com": [0, 0, 0], "inertia": {"ixx": IP, "iyy": IP, "izz": IP}},
                   {"name": "distal", "mass": m, "com": [0, -c, 0], "inertia": {"ixx": izz, "iyy": izz / 2, "izz": izz}}],
        # joint Z = input Y: rotation about the world Y axis once mounted on the base below
        "joint": {"type": "revolute", "origin": {"rpy": [-H, 0, 0]},
                  "limits": {"lower": -3, "upper": 3, "velocity": 3, "acceleration": 10, "effort": 100}},
    }


@pytest.fixture(scope="module")
def planar(tmp_path_factory):
    folder = tmp_path_factory.mktemp("planar")
    base = {
        "identifier": {"type": "base", "id": 9, "size": "small", "revision": 1}, "name": "planar_base", "kind": "base",
        "escs": [{"implemented": [0, 1], "ports": {0: "master", 1: "out"}}],
        # output Z along world X: the arm stretches horizontally at q = 0
        "connectors": [{"name": "out", "gender": "male", "pose": {"xyz": [0, 0, 0.5], "rpy": [0, H, 0]}}],
        "bodies": [{"name": "body", "mass": 5, "com": [0, 0, 0.2], "inertia": {"ixx": 0.1, "iyy": 0.1, "izz": 0.1}}],
    }
    for d in (base, _pivot("pivot_1", 11, M1, C1, L1, I1), _pivot("pivot_2", 12, M2, C2, 0.3, I2)):
        (folder / f"{d['name']}.yaml").write_text(yaml.safe_dump(d))
    catalog = load_catalog([folder], include_default=False)
    asm = parse_assembly({"name": "planar", "modules": [
        {"name": "b", "module": "planar_base"},
        {"name": "j1", "module": "pivot_1", "parent": "b", "connector": "out"},
        {"name": "j2", "module": "pivot_2", "parent": "j1", "connector": "output"}]})
    return build_robot(read_assembly(asm, catalog).snapshot, catalog)


def test_two_link_closed_form(planar):
    dyn = planar.dynamics
    rng = np.random.default_rng(3)
    for _ in range(20):
        q1, q2 = q = rng.uniform(-3, 3, 2)
        v1, v2 = v = rng.uniform(-2, 2, 2)
        h = M2 * L1 * C2
        M = np.array([
            [I1 + M1 * C1**2 + IP + MP * L1**2 + I2 + M2 * (L1**2 + C2**2 + 2 * L1 * C2 * math.cos(q2)),
             I2 + M2 * C2**2 + h * math.cos(q2)],
            [I2 + M2 * C2**2 + h * math.cos(q2), I2 + M2 * C2**2],
        ])
        # rotation about +Y takes the link from +X towards -Z: gravity helps positive angles
        g = -G * np.array([
            (M1 * C1 + MP * L1 + M2 * L1) * math.cos(q1) + M2 * C2 * math.cos(q1 + q2),
            M2 * C2 * math.cos(q1 + q2),
        ])
        c = h * math.sin(q2) * np.array([-(2 * v1 * v2 + v2**2), v1**2])
        np.testing.assert_allclose(dyn.crba(q), M, atol=1e-12)
        np.testing.assert_allclose(dyn.gravity(q), g, atol=1e-12)
        np.testing.assert_allclose(dyn.nonlinear_effects(q, v), g + c, atol=1e-12)
    tip = dyn.frame_pose(dyn.frame_id("ee_A"), np.zeros(2))
    np.testing.assert_allclose(tip[:3, 3], [L1 + 0.3, 0, 0.5], atol=1e-12)


# --- two modules on a fixed joint equal one hand-merged body -------------------------------

def _rpy_matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def test_fixed_joint_equals_hand_merged_body(tmp_path, catalog):
    ma, ca, Ia = 0.9, np.array([0.01, 0.0, 0.1]), np.diag([0.004, 0.005, 0.002])
    mb, cb = 0.6, np.array([0.0, 0.02, 0.05])
    Ib = np.array([[0.002, 0.0003, 0.0], [0.0003, 0.0025, -0.0002], [0.0, -0.0002, 0.001]])
    p_ab, rpy_ab = np.array([0.02, 0.0, 0.2]), (0.3, 0.0, 0.2)  # link_a output = link_b input
    p_out = np.array([0.0, 0.0, 0.1])  # link_b output in its input frame
    R = _rpy_matrix(*rpy_ab)
    # hand merge in link_a's frame: parallel-axis theorem about the joint CoM
    m = ma + mb
    cb_a = p_ab + R @ cb
    c = (ma * ca + mb * cb_a) / m

    def shift(mass, d):
        return mass * (d @ d * np.eye(3) - np.outer(d, d))

    I = Ia + shift(ma, ca - c) + R @ Ib @ R.T + shift(mb, cb_a - c)
    out_pos = p_ab + R @ p_out

    def link(name, ident, mass, com, inertia, pose):
        return {
            "identifier": {"type": "link", "id": ident, "size": "medium", "revision": 1}, "name": name, "kind": "link",
            "escs": [{"implemented": [0, 1], "ports": {0: "input", 1: "output"}}],
            "connectors": [{"name": "input", "gender": "female"}, {"name": "output", "gender": "male", "pose": pose}],
            "bodies": [{"name": "body", "mass": float(mass), "com": [float(x) for x in com],
                        "inertia": {"ixx": float(inertia[0, 0]), "iyy": float(inertia[1, 1]), "izz": float(inertia[2, 2]),
                                    "ixy": float(inertia[0, 1]), "ixz": float(inertia[0, 2]), "iyz": float(inertia[1, 2])}}],
        }

    rpy = [float(x) for x in rpy_ab]
    docs = [
        link("link_a", 21, ma, ca, Ia, {"xyz": p_ab.tolist(), "rpy": rpy}),
        link("link_b", 22, mb, cb, Ib, {"xyz": p_out.tolist()}),
        link("link_ab", 23, m, c, I, {"xyz": out_pos.tolist(), "rpy": rpy}),
    ]
    for d in docs:
        (tmp_path / f"{d['name']}.yaml").write_text(yaml.safe_dump(d))
    cat = load_catalog([tmp_path])

    def robot(*links):
        mods = [{"name": "b", "module": "base_single"},
                {"name": "y", "module": "joint_straight_l", "parent": "b", "connector": "branch_1"},
                {"name": "p", "module": "joint_elbow_l", "parent": "y", "connector": "output"}]
        parent = "p"
        for i, name in enumerate(links):
            mods.append({"name": f"l{i}", "module": name, "parent": parent, "connector": "output"})
            parent = f"l{i}"
        return build_robot(read_assembly(parse_assembly({"name": "x", "modules": mods}), cat).snapshot, cat)

    two, one = robot("link_a", "link_b"), robot("link_ab")
    assert len(two.bodies.bodies) == len(one.bodies.bodies) + 1
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, v = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        np.testing.assert_allclose(two.dynamics.crba(q), one.dynamics.crba(q), atol=1e-12)
        np.testing.assert_allclose(two.dynamics.nonlinear_effects(q, v), one.dynamics.nonlinear_effects(q, v), atol=1e-11)
        tip2, tip1 = (r.dynamics.frame_pose(r.dynamics.frame_id("ee_A"), q) for r in (two, one))
        np.testing.assert_allclose(tip2, tip1, atol=1e-12)
