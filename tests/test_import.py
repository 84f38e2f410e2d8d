"""Module libraries of other tools (Timor's JSON, CONCERT's modular_hhcm YAML) as catalog
files: a robot built from them has the sources' masses, inertias, joint axes and limits, and
what the sources cannot say is asked for by file and field."""

import json
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from plugwork.app.cli import main
from plugwork.assembly import Assembly, Mounted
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


def _stl(path: Path, size: float, binary: bool = True) -> bytes:
    """An STL box of edge `size` (m), binary or ASCII, as module libraries ship meshes."""
    import struct

    s = size / 2
    corners = [np.array([x, y, z]) * s for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4),
             (1, 5, 7), (1, 7, 3)]
    triangles = [[corners[i] for i in f] for f in faces]
    path.parent.mkdir(parents=True, exist_ok=True)
    if binary:
        path.write_bytes(b"box".ljust(80, b" ") + struct.pack("<I", len(triangles)) + b"".join(
            struct.pack("<12fH", *np.cross(b - a, c - a), *a, *b, *c, 0) for a, b, c in triangles))
    else:
        lines = ["solid box"]
        for a, b, c in triangles:
            n = np.cross(b - a, c - a)
            lines += [f"facet normal {n[0]:g} {n[1]:g} {n[2]:g}", "outer loop",
                      *(f"vertex {p[0]:g} {p[1]:g} {p[2]:g}" for p in (a, b, c)), "endloop", "endfacet"]
        path.write_text("\n".join(lines + ["endsolid box"]) + "\n")
    return path.read_bytes()


def _with_meshes(tmp_path: Path) -> tuple[Path, Path, Path, dict]:
    """The test modules as the libraries publish them, with meshes: the CONCERT JSON and YAML
    ones by package://modular/... (the YAML one's an ASCII STL), the Timor one by a path
    beside its file."""
    package = tmp_path / "ros" / "modular"
    meshes = {"yaw": _stl(package / "resources" / "meshes" / "yaw_proximal.stl", 0.1),
              "elbow": _stl(package / "resources" / "meshes" / "elbow_distal.stl", 0.08, binary=False),
              "timor": _stl(tmp_path / "timor" / "meshes" / "proximal.stl", 0.09)}
    yaw = json.loads((DATA / "concert_yaw.json").read_text())
    yaw["Bodies"][0]["Geometry"]["Visual"] = [{"type": "mesh", "pose": np.eye(4).tolist(), "parameters": {
        "file": "package://modular/resources/meshes/yaw_proximal.stl", "scale": [1, 1, 1]}}]
    (tmp_path / "concert").mkdir()
    concert_json = tmp_path / "concert" / "concert_yaw.json"
    concert_json.write_text(json.dumps(yaw))
    joint = yaml.safe_load((DATA / "concert_joint.yaml").read_text())
    joint["visual"] = {"body_2": {"type": "mesh", "pose": {"x": 0, "y": 0, "z": 0, "roll": 0, "pitch": 0, "yaw": 0},
                                  "parameters": {"file": "package://modular/resources/meshes/elbow_distal.stl",
                                                 "scale": [1, 1, 1]}}}
    concert_yaml = tmp_path / "concert" / "concert_joint.yaml"
    concert_yaml.write_text(yaml.safe_dump(joint))
    (tmp_path / "concert" / "concert_link.yaml").write_text((DATA / "concert_link.yaml").read_text())
    timor = json.loads((DATA / "timor_modules.json").read_text())
    timor[0]["bodies"][0]["visual"] = {"type": "mesh", "parameters": {"file": "meshes/proximal.stl", "scale": 1.0},
                                       "pose": np.eye(4).tolist()}
    timor_json = tmp_path / "timor" / "timor_modules.json"
    timor_json.write_text(json.dumps(timor))
    return concert_json, concert_yaml, timor_json, meshes


def test_published_meshes_are_resolved_copied_and_the_catalog_stands_alone(tmp_path):
    """Modules whose meshes are package://modular/... (CONCERT) or beside the file (Timor):
    imported with --package-path, the meshes are copied into the catalog folder (an ASCII
    STL, which MuJoCo cannot read, as binary STL), which loads moved to another place, builds
    a robot, and gives MuJoCo those meshes."""
    import shutil

    import mujoco

    concert_json, concert_yaml, timor_json, meshes = _with_meshes(tmp_path)
    out = tmp_path / "catalog"
    mapping = str(DATA / "mapping.yaml")
    package = f"modular={tmp_path / 'ros' / 'modular'}"
    assert main(["catalog", "import", "--format", "concert", str(concert_json), str(concert_yaml),
                 str(concert_json.parent / "concert_link.yaml"), "--mapping", mapping, "--package-path", package,
                 "--out", str(out)]) == 0
    assert main(["catalog", "import", "--format", "timor", str(timor_json), "--mapping", mapping, "--out", str(out)]) == 0
    assert (out / "meshes" / "concert_yaw" / "yaw_proximal.stl").read_bytes() == meshes["yaw"]
    converted = (out / "meshes" / "concert_joint" / "elbow_distal.stl").read_bytes()
    assert meshes["elbow"].startswith(b"solid") and len(converted) == 84 + 50 * 12
    assert (out / "meshes" / "timor_joint" / "proximal.stl").read_bytes() == meshes["timor"]
    written = yaml.safe_load((out / "concert_yaw.yaml").read_text())
    assert written["bodies"][0]["visual"][0]["shape"]["mesh"] == "meshes/concert_yaw/yaw_proximal.stl"
    moved = tmp_path / "elsewhere"
    shutil.copytree(out, moved)
    shutil.rmtree(out)
    shutil.rmtree(tmp_path / "ros")
    robot, catalog = _robot(moved)
    model = mujoco.MjModel.from_xml_string(robot.file("robot.mjcf.xml"))
    assert model.nmesh == 2  # the Timor joint's and the CONCERT joint's (the yaw module is not in this arm)
    np.testing.assert_allclose(sorted(np.ptp(model.mesh_vert[model.mesh_vertadr[k]:model.mesh_vertadr[k] + model.mesh_vertnum[k]],
                                             axis=0).max() for k in range(model.nmesh)), [0.08, 0.09], atol=1e-6)
    assert "meshes/concert_joint/elbow_distal.stl" in robot.file("robot.urdf")


@pytest.mark.parametrize("case, said", [
    ("no package path", "is in package 'modular': say where it is with --package-path modular=DIR"),
    ("missing file", "no such file"),
    ("unreadable", "MuJoCo reads binary STL, OBJ and MSH, and trimesh cannot convert this one"),
])
def test_a_mesh_that_cannot_be_used_is_named_and_nothing_is_written(tmp_path, capsys, case, said):
    concert_json, concert_yaml, _, _ = _with_meshes(tmp_path)
    args = []
    if case != "no package path":
        args = ["--package-path", f"modular={tmp_path / 'ros' / 'modular'}"]
    if case == "missing file":
        (tmp_path / "ros" / "modular" / "resources" / "meshes" / "elbow_distal.stl").unlink()
    if case == "unreadable":  # a mesh file that is none
        bad = tmp_path / "ros" / "modular" / "resources" / "meshes" / "elbow_distal.ply"
        bad.write_text("not a mesh\n")
        concert_yaml.write_text(concert_yaml.read_text().replace("elbow_distal.stl", "elbow_distal.ply"))
    out = tmp_path / "catalog"
    code = main(["catalog", "import", "--format", "concert", str(concert_json), str(concert_yaml), "--mapping",
                 str(DATA / "mapping.yaml"), *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and said in err, err
    if case != "unreadable":  # named where the source names it (an unreadable one: by its file)
        assert f"{concert_yaml}: bodies.1.visual.0.shape.mesh: " in err, err
    assert not out.exists() or not any(out.rglob("*"))
    assert main(["catalog", "import", "--format", "concert", str(concert_json), "--package-path", "modular",
                 "--out", str(out)]) == 2
    assert "--package-path: expected NAME=DIR" in capsys.readouterr().err


def test_gazebo_model_uris_are_found_on_the_model_path(tmp_path, capsys, monkeypatch):
    """A mesh named as Gazebo names it (model://NAME/PATH) is found in model NAME's folder on
    GZ_SIM_RESOURCE_PATH (or given with --package-path); without either, it is named."""
    _, _, timor_json, meshes = _with_meshes(tmp_path)
    models = tmp_path / "gz_models"
    (models / "timor_parts").mkdir(parents=True)
    (tmp_path / "timor" / "meshes").rename(models / "timor_parts" / "meshes")
    timor_json.write_text(timor_json.read_text().replace('"meshes/proximal.stl"', '"model://timor_parts/meshes/proximal.stl"'))
    args = ["catalog", "import", "--format", "timor", str(timor_json), "--mapping", str(DATA / "mapping.yaml")]
    monkeypatch.delenv("GZ_SIM_RESOURCE_PATH", raising=False)
    monkeypatch.delenv("GAZEBO_MODEL_PATH", raising=False)
    assert main([*args, "--out", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert "is in model 'timor_parts': say where it is with --package-path timor_parts=DIR" in err, err
    assert "GZ_SIM_RESOURCE_PATH" in err and not (tmp_path / "none").exists()
    monkeypatch.setenv("GZ_SIM_RESOURCE_PATH", f"{tmp_path / 'elsewhere'}{os.pathsep}{models}")
    assert main([*args, "--out", str(tmp_path / "catalog")]) == 0
    assert (tmp_path / "catalog" / "meshes" / "timor_joint" / "proximal.stl").read_bytes() == meshes["timor"]
    monkeypatch.delenv("GZ_SIM_RESOURCE_PATH")
    assert main([*args, "--package-path", f"timor_parts={models / 'timor_parts'}", "--out", str(tmp_path / "c2")]) == 0
    assert (tmp_path / "c2" / "meshes" / "timor_joint" / "proximal.stl").read_bytes() == meshes["timor"]
