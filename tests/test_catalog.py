"""The module catalog: schema, default family, identifiers, layering and clear errors."""

import shutil

import pytest
import yaml

from plugwork.catalog import DEFAULT_DIR, Identifier, load_catalog
from plugwork.errors import CatalogError


def test_default_family_covers_what_a_cobot_needs(catalog):
    kinds = {d.name: d for d in catalog.by_code.values()}
    assert {"base_single", "base_dual", "hub", "link_straight", "link_90", "pen_tool", "gripper"} <= set(kinds)
    joints = [d for d in kinds.values() if d.joint]
    assert {(d.identifier.id, d.identifier.size) for d in joints} >= {(1, "medium"), (1, "large"), (2, "medium"), (2, "large")}
    # both distal wirings occur
    ports = {next(p for p, c in d.escs[0].ports.items() if c == "output") for d in joints}
    assert ports == {1, 2}
    for d in joints:
        mass = sum(b.mass for b in d.bodies)
        assert 2.0 <= mass <= 4.0 and 50 <= d.joint.limits.effort <= 160
    assert len(kinds["base_dual"].escs) == 2 and len(kinds["base_dual"].outputs) == 5
    assert len(kinds["base_single"].outputs) == 3


@pytest.mark.parametrize("code", [0x01010301, 0x02020301, 0x050A01FF, 0x04FF0300])
def test_product_code_round_trip(code):
    assert Identifier.from_product_code(code).product_code == code


def test_identifier_layout():
    ident = Identifier(type="end_effector", id=2, size="medium", revision=5)
    assert ident.product_code == (3 << 24) | (2 << 16) | (2 << 8) | 5


def _copy_default(tmp_path, name):
    shutil.copy(DEFAULT_DIR / f"{name}.yaml", tmp_path / f"{name}.yaml")
    return tmp_path / f"{name}.yaml"


def _edit(path, change):
    data = yaml.safe_load(path.read_text())
    change(data)
    path.write_text(yaml.safe_dump(data))


def test_user_folder_overrides_default(tmp_path, catalog):
    path = _copy_default(tmp_path, "link_straight")
    _edit(path, lambda d: d["bodies"][0].update(mass=1.25))
    layered = load_catalog([tmp_path])
    code = catalog.by_name("link_straight").identifier.product_code
    assert layered.lookup(code).bodies[0].mass == 1.25
    assert catalog.lookup(code).bodies[0].mass == 0.9
    assert layered.sources[code] == path


@pytest.mark.parametrize(
    "change, field, words",
    [
        (lambda d: d["bodies"][0].update(mass=0.0), "bodies.0.mass", "greater than 0"),
        (lambda d: d["bodies"][0]["inertia"].update(ixx=-0.001), "bodies.0.inertia", "positive definite"),
        (lambda d: d["bodies"][0]["inertia"].update(ixx=0.0001, iyy=0.0001, izz=0.01), "bodies.0.inertia", "triangle"),
        (lambda d: d["joint"]["limits"].update(lower=1.0, upper=-1.0), "joint.limits", "below upper"),
        (lambda d: d["escs"][0]["ports"].update({1: "nowhere"}), "(top level)", "no connector"),
        (lambda d: d.pop("connectors"), "connectors", "Field required"),
        (lambda d: d["identifier"].update(size="huge"), "identifier.size", "small"),
    ],
)
def test_bad_description_names_file_and_field(tmp_path, change, field, words):
    path = _copy_default(tmp_path, "joint_straight_l")
    _edit(path, change)
    with pytest.raises(CatalogError) as e:
        load_catalog([tmp_path])
    assert str(path) in str(e.value) and field in str(e.value) and words in str(e.value)


def _cia402(d):
    return d["joint"]["drive"]["cia402"]


@pytest.mark.parametrize(
    "change, field, words",
    [
        (lambda d: _cia402(d)["outputs"][0].pop("value"), "joint.drive.cia402", "needs the value it is sent"),
        (lambda d: _cia402(d)["inputs"][0].update(value=1), "joint.drive.cia402", "an input takes no value"),
        (lambda d: _cia402(d)["outputs"][0].update(value=70000), "joint.drive.cia402", "does not fit 16 bits"),
        (lambda d: _cia402(d)["inputs"][0].update(object=0x6064), "joint.drive.cia402.inputs.0.object", "mapped anyway"),
        (lambda d: _cia402(d)["inputs"][0].update(name="max_torque"), "joint.drive.cia402", "each name and each object once"),
        (lambda d: _cia402(d)["inputs"][0].update(bits=12), "joint.drive.cia402.inputs.0.bits", "8, 16 or 32"),
    ],
)
def test_a_drives_further_objects_are_checked_by_field(tmp_path, change, field, words):
    path = _copy_default(tmp_path, "joint_elbow_m_cia402")
    _edit(path, change)
    with pytest.raises(CatalogError) as e:
        load_catalog([tmp_path])
    assert str(path) in str(e.value) and field in str(e.value) and words in str(e.value), str(e.value)


def test_duplicate_identifier_in_one_folder(tmp_path):
    a = _copy_default(tmp_path, "link_straight")
    b = tmp_path / "copy.yaml"
    b.write_text(a.read_text().replace("name: link_straight", "name: link_copy"))
    with pytest.raises(CatalogError, match="already described by"):
        load_catalog([tmp_path])


def test_unknown_identifier_names_the_slave(catalog):
    with pytest.raises(CatalogError, match=r"slave 7: unknown module joint id=9 size=large rev=1"):
        catalog.lookup(Identifier(type="joint", id=9, size="large", revision=1).product_code, where="slave 7")
    with pytest.raises(CatalogError, match=r"slave 3: product code 0x09000000 has type 9"):
        catalog.lookup(0x09000000, where="slave 3")


def test_missing_folder_and_bad_yaml(tmp_path):
    with pytest.raises(CatalogError, match="does not exist"):
        load_catalog([tmp_path / "nope"])
    (tmp_path / "broken.yaml").write_text("identifier: [unclosed\n")
    with pytest.raises(CatalogError, match="broken.yaml: not valid YAML"):
        load_catalog([tmp_path])
