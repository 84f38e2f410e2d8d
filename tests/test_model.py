"""From modules to URDF/SRDF: structure, loading, stable names, reproducibility, errors."""

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from conftest import EXAMPLES, snapshot_of
from mj import load_urdf
from plugwork.assembly import parse_assembly
from plugwork.bus import build_virtual_bus, mounts_of, parse_snapshot
from plugwork.catalog import Identifier
from plugwork.errors import AssemblyError, CatalogError, ModelError
from plugwork.examples import load_example
from plugwork.model import build_robot


@pytest.mark.parametrize("name", EXAMPLES)
def test_urdf_matches_the_body_tree(robots, name):
    robot = robots[name]
    root = ET.fromstring(robot.urdf)
    links = [l.get("name") for l in root.iter("link")]
    assert links == [b.name for b in robot.bodies.bodies] + [f.name for f in robot.bodies.frames]
    joints = {j.get("name"): j for j in root.iter("joint")}
    moving = [n for n, j in joints.items() if j.get("type") == "revolute"]
    assert len(moving) == robot.dof == robot.dynamics.nv
    for info in robot.joints:
        limit = joints[info.name].find("limit")
        assert float(limit.get("effort")) == info.effort and float(limit.get("upper")) == info.upper
    assert robot.dynamics.model.nq == robot.dof


@pytest.mark.parametrize("name", EXAMPLES)
def test_urdf_and_srdf_load_in_pinocchio_and_mujoco(robots, name, tmp_path):
    robot = robots[name]
    model = pin.buildModelFromXML(robot.urdf)
    srdf = tmp_path / "robot.srdf"
    srdf.write_text(robot.srdf)
    pin.loadReferenceConfigurations(model, str(srdf), False)
    np.testing.assert_array_equal(model.referenceConfigurations["home"], robot.q_home)
    geom = pin.buildGeomFromUrdfString(model, robot.urdf, pin.GeometryType.COLLISION)
    geom.addAllCollisionPairs()
    link_of = lambda i: model.frames[geom.geometryObjects[i].parentFrame].name
    pair_of = lambda p: frozenset((link_of(p.first), link_of(p.second)))
    disabled = {frozenset((d.get("link1"), d.get("link2"))) for d in ET.fromstring(robot.srdf).findall("disable_collisions")}
    expected = sum(pair_of(p) in disabled for p in geom.collisionPairs)
    before = len(geom.collisionPairs)
    pin.removeCollisionPairs(model, geom, str(srdf), False)
    # Pinocchio pairs geometries on different joints only: every such pair the matrix
    # disables (adjacent across an actuated joint, or never colliding) must go, and no other
    assert before - len(geom.collisionPairs) == expected >= robot.dof > 0
    assert not any(pair_of(p) in disabled for p in geom.collisionPairs)
    m = load_urdf(robot.urdf)
    assert m.nv == robot.dof and m.nbody == len(robot.bodies.bodies) + len(robot.bodies.frames) + 1


def test_srdf_groups_and_end_effectors(robots):
    root = ET.fromstring(robots["two_arms"].srdf)
    groups = {g.get("name"): g for g in root.findall("group")}
    assert {"chain_A", "chain_B", "robot", "tool_A", "tool_B"} == set(groups)
    assert groups["chain_A"].find("chain").attrib == {"base_link": "base_link", "tip_link": "ee_A"}
    ees = {e.get("name"): e.attrib for e in root.findall("end_effector")}
    assert ees["ee_B"]["parent_group"] == "chain_B" and ees["ee_B"]["group"] == "tool_B"
    home = root.find("group_state")
    assert home.get("name") == "home" and len(home.findall("joint")) == 8


def _semantics(robot):
    root = ET.fromstring(robot.srdf)
    return (
        [c.tip for c in robot.chains],
        sorted(g.get("name") for g in root.findall("group")),
        sorted(e.get("name") for e in root.findall("end_effector")),
    )


def test_inserting_a_joint_keeps_semantic_names(robots):
    four, five = robots["arm4_pen"], robots["arm5_pen"]
    assert five.dof == four.dof + 1
    assert _semantics(four) == _semantics(five) == (["ee_A"], ["chain_A", "robot", "tool_A"], ["ee_A"])
    # both TCP frames exist in the dynamics under the same name
    for r in (four, five):
        r.dynamics.frame_id("ee_A")


def test_hub_names_chains_by_branch(robots):
    assert [c.name for c in robots["hub_tree"].chains] == ["A2", "A3"]
    assert [c.tool_kind for c in robots["hub_tree"].chains] == ["pen", "gripper"]
    # both chains share the joints before the hub
    a2, a3 = robots["hub_tree"].chains
    assert a2.joints[:2] == a3.joints[:2] and a2.joints[2] != a3.joints[2]


@pytest.mark.parametrize("name", EXAMPLES)
def test_saved_snapshot_reproduces_the_urdf_byte_for_byte(robots, catalog, name):
    saved = snapshot_of(name, catalog).to_json()
    again = build_robot(parse_snapshot(json.loads(saved)), catalog)
    assert again.urdf == robots[name].urdf and again.srdf == robots[name].srdf


def test_mount_rotation_turns_the_child(catalog):
    base = load_example("arm4_pen").model_dump()
    base["modules"][1]["omega_deg"] = 90.0
    asm = parse_assembly(base)
    bus = build_virtual_bus(asm, catalog)
    turned = build_robot(bus.snapshot(), catalog, mounts=mounts_of(asm))
    straight = build_robot(bus.snapshot(), catalog)
    q = np.array([0.0, 0.7, 0.3, 0.2])
    tip = lambda r: r.dynamics.frame_pose(r.dynamics.frame_id("ee_A"), q)[:3, 3]
    a, b = tip(turned), tip(straight)
    # Ω = 90° about the vertical yaw axis: same height and radius, rotated by 90° in the plane
    assert a[2] == pytest.approx(b[2]) and math.hypot(a[0], a[1]) == pytest.approx(math.hypot(b[0], b[1]))
    assert math.atan2(a[1], a[0]) - math.atan2(b[1], b[0]) == pytest.approx(math.pi / 2)


def _records(name, catalog):
    return json.loads(snapshot_of(name, catalog).to_json())["slaves"]


def _build(records, catalog):
    return build_robot(parse_snapshot({"slaves": records}), catalog)


def test_unknown_module_names_its_slave(catalog):
    records = _records("arm4_pen", catalog)
    records[4]["product_code"] = Identifier(type="joint", id=7, size="large", revision=3).product_code
    with pytest.raises(CatalogError, match="slave 5: unknown module joint id=7 size=large rev=3"):
        _build(records, catalog)


def test_vendor_mismatch(catalog):
    records = _records("arm4_pen", catalog)
    records[2]["vendor_id"] = 0x2
    with pytest.raises(CatalogError, match="slave 3: vendor id 0x00000002"):
        _build(records, catalog)


def test_descriptor_that_contradicts_the_catalog(catalog):
    records = _records("arm4_pen", catalog)
    records[1]["port_descriptor"] = 0xFF  # joint_straight_l implements ports 0 and 1 only
    with pytest.raises(ModelError, match=r"slave 2: port descriptor says ports \[0, 1, 2, 3\]"):
        _build(records, catalog)


def test_first_slave_must_be_a_base(catalog):
    records = _records("arm4_pen", catalog)[1:]
    for i, r in enumerate(records, start=1):
        r["position"] = i
    with pytest.raises(ModelError, match="slave 1: the first slave is a joint_straight_l"):
        _build(records, catalog)


def test_missing_second_esc_of_a_base(catalog):
    records = _records("two_arms", catalog)
    # ESC 1 of the base replaced by a link: same place on the ring, another module
    records[1]["product_code"] = Identifier(type="link", id=1, size="medium", revision=1).product_code
    records[1]["serial"] = 9999
    with pytest.raises(ModelError, match="slave 2 .* expected ESC 1 of the same base_dual"):
        _build(records, catalog)


def test_child_on_a_port_without_connector(catalog):
    records = _records("arm4_pen", catalog)
    # the elbow (slave 3) wires its output to port 2; claim the link hangs on port 1 instead
    records[2]["dl_status"] = 0x0001 | (1 << 4) | (1 << 9) | (1 << 5) | (1 << 11) | (1 << 12) | (1 << 14)
    with pytest.raises(ModelError, match="slave 4 \\(on port 1 of slave 3, a joint_elbow_l\\): that port serves no connector"):
        _build(records, catalog)


def test_assembly_errors_name_the_module(catalog):
    with pytest.raises(AssemblyError, match="modules.1 \\(x\\): base .* has no output connector 'nope'"):
        build_virtual_bus(parse_assembly({"name": "t", "modules": [
            {"name": "base", "module": "base_single"},
            {"name": "x", "module": "pen_tool", "parent": "base", "connector": "nope"}]}), catalog)
    with pytest.raises(CatalogError, match="no module named 'warp_drive'"):
        build_virtual_bus(parse_assembly({"name": "t", "modules": [{"name": "base", "module": "warp_drive"}]}), catalog)
    with pytest.raises(AssemblyError, match="parent 'ghost' must be listed before it"):
        parse_assembly({"name": "t", "modules": [
            {"name": "base", "module": "base_single"}, {"name": "x", "module": "hub", "parent": "ghost", "connector": "a"}]})
