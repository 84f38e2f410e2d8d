"""Third-party slaves: a vendor's ESI file imported into the catalog (tests/data/esi, written as
vendors publish them), matched on the bus by vendor and product code, its unit serial read
from 0x1018:04 when the SII says 0, and a robot built and run from it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from plugwork.app.cli import main
from plugwork.assembly import load_assembly
from plugwork.catalog import load_catalog
from plugwork.catalog.importing import Mapping, import_modules
from plugwork.errors import CatalogError

DATA = Path(__file__).parent / "data" / "esi"
ESI, MAPPING = DATA / "ExampleMotion_XD.xml", DATA / "mapping.yaml"
VENDOR = 0x00000A5D


def _mapping(tmp_path: Path, edit) -> Path:
    data = yaml.safe_load(MAPPING.read_text())
    edit(data["modules"])
    path = tmp_path / "mapping.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _arm(tmp_path: Path) -> Path:
    """arm4_cia402 whose elbow and wrist are imported XD1-40 drives."""
    from plugwork.examples import load_example

    a = load_example("arm4_cia402").model_dump(mode="json")
    for m in a["modules"]:
        if m["name"] in ("elbow", "wrist"):
            m["module"] = "elbow_xd1"
    a["name"] = "arm4_xd1"
    path = tmp_path / "arm4_xd1.yaml"
    path.write_text(yaml.safe_dump(a, sort_keys=False))
    return path


def test_an_esi_file_is_imported_with_its_identity_units_and_the_mappings_mechanics(tmp_path, capsys):
    out = tmp_path / "catalog"
    assert main(["catalog", "import", "--format", "esi", str(ESI), "--mapping", str(MAPPING), "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert sorted(Path(p).name for p in report["written"]) == ["elbow_xd1.yaml", "straight_xd2.yaml"]
    # the type listed twice: the newest revision, said; the DC op-modes the file offers, said
    assert any("XD1-40: revisions 0x00010000, 0x00020000; the description is the newest's" in n for n in report["notes"])
    assert any("DC op-modes DC (AssignActivate #x0300)" in n for n in report["notes"])
    catalog = load_catalog([out])
    elbow, straight = catalog.by_name("elbow_xd1"), catalog.by_name("straight_xd2")
    assert elbow.bus_identity == (VENDOR, 0x140, 0x00020000) and straight.bus_identity == (VENDOR, 0x280, 0x00010000)
    # the ESI's side: ports from Physics, the CoE mailbox, the units from the dictionary's defaults
    assert elbow.escs[0].implemented == (0, 1) and elbow.escs[0].mailbox == "coe"
    assert elbow.joint.gear_ratio == 100 and elbow.joint.drive.profile == "cia402"
    assert (elbow.joint.drive.cia402.counts_per_revolution, elbow.joint.drive.cia402.rated_torque) == (131072, 0.3)
    # the mapping's side: mechanics, and what the file has no value for (XD2-80's rated torque)
    assert elbow.bodies[0].mass == 1.7 and elbow.joint.limits.effort == 90.0
    assert straight.joint.drive.cia402.rated_torque == 0.6 and straight.joint.drive.cia402.hold == "quick_stop"
    # found on the bus by vendor, product and revision, not by plugwork's encoding
    assert catalog.find(VENDOR, 0x140, 0x00020000) == elbow
    with pytest.raises(CatalogError, match=r"slave 4: unknown slave: vendor 0x00000A5D product 0x00000140 revision "
                                           r"0x00010000 is not plugwork's encoding"):
        catalog.lookup_slave(VENDOR, 0x140, 0x00010000, where="slave 4")


def test_an_esi_device_or_mapping_that_cannot_make_a_module_is_refused_by_file_and_field(tmp_path):
    def refused(mapping: Path, devices=(), files=(ESI,)) -> str:
        with pytest.raises(CatalogError) as e:
            import_modules("esi", list(files), Mapping.load(mapping), devices)
        return str(e.value)

    # the first revision maps position mode only, and its mapping is fixed
    old = _mapping(tmp_path, lambda m: m.update({"XD1-40@0x00010000": m["XD1-40"]}))
    assert (f"{ESI}: XD1-40@0x00010000: RxPdo: the fixed mapping lacks 0x6060:00 (modes of operation) (8 bits) and 1 more"
            in refused(old, ("XD1-40",)))
    # without the mapping's rated torque: 0x6076 has no default in the file
    bare = _mapping(tmp_path, lambda m: m["XD2-80"].pop("cia402"))
    assert (f"{ESI}: XD2-80@0x00010000: cia402.rated_torque: no default for 0x6076:00 (motor rated torque) in the file; give it in the mapping "
            "file under modules.XD2-80.cia402.rated_torque" in refused(bare, ("XD2-80",)))
    # a device the mapping does not describe is not skipped; a device type that is not in the file is named
    one = _mapping(tmp_path, lambda m: m.pop("XD2-80"))
    assert "XD2-80@0x00010000: not in the mapping file: describe it under modules.XD2-80" in refused(one)
    assert "--device XD9: no device of that type in" in refused(MAPPING, ("XD9",))
    # mechanics the ESI cannot give, a port the device does not have
    holes = _mapping(tmp_path, lambda m: (m["XD1-40"].pop("bodies"), m["XD1-40"]["ports"].update({2: "output"})))
    text = refused(holes, ("XD1-40",))
    assert "XD1-40@0x00020000: bodies: an ESI file does not say it; give it in the mapping file under modules.XD1-40.bodies" in text
    # a file that is not ESI
    bad = tmp_path / "not_esi.xml"
    bad.write_text("<EtherCATConfig><Config/></EtherCATConfig>")
    assert f"{bad}: the root element is <EtherCATConfig>, an ESI file's is <EtherCATInfo>" in refused(MAPPING, files=(bad,))
    # and through the command line: exit 2, nothing written
    out = tmp_path / "never"
    assert main(["catalog", "import", "--format", "esi", str(ESI), "--mapping", str(one), "--out", str(out)]) == 2
    assert not out.exists()


def test_two_descriptions_of_one_third_party_identity_are_refused(tmp_path):
    out = tmp_path / "catalog"
    assert main(["catalog", "import", "--format", "esi", str(ESI), "--mapping", str(MAPPING), "--out", str(out)]) == 0
    twin = yaml.safe_load((out / "elbow_xd1.yaml").read_text())
    twin["name"], twin["identifier"]["id"] = "elbow_xd1_copy", 42
    (out / "elbow_xd1_copy.yaml").write_text(yaml.safe_dump(twin))
    with pytest.raises(CatalogError, match=r"elbow_xd1(_copy)?.yaml: match \(vendor 0x00000A5D product 0x00000140 revision "
                                           r"0x00020000\) is already .*catalog/elbow_xd1(_copy)?.yaml's"):
        load_catalog([out])


def test_a_robot_of_imported_drives_is_built_and_its_units_keep_the_serial_of_their_identity_object(tmp_path):
    """The emulated XD1-40s report serial 0 in their SII, as many commercial drives do; the
    virtual bus reads 0x1018:04 as a master would, and the units keep their serials."""
    from plugwork.bus.backends import read_assembly
    from plugwork.model import build_robot

    out = tmp_path / "catalog"
    assert main(["catalog", "import", "--format", "esi", str(ESI), "--mapping", str(MAPPING), "--out", str(out)]) == 0
    catalog = load_catalog([out])
    assembly = load_assembly(_arm(tmp_path))
    reading = read_assembly(assembly, catalog)
    imported = [s for s in reading.snapshot.slaves if s.vendor_id == VENDOR]
    assert len(imported) == 2 and all(s.serial for s in imported)
    robot = build_robot(reading.snapshot, catalog, mounts=reading.mounts)
    assert robot.dof == 4
    units = {m.serial: m.description.name for m in robot.modules.modules}
    assert sorted(n for n in units.values() if n == "elbow_xd1") == ["elbow_xd1"] * 2
    assert {s.serial for s in imported} <= set(units)
    np.testing.assert_allclose([j.armature for j in robot.joints][2:], 1.6e-05 * 100**2)


@pytest.mark.slow
def test_imported_drives_over_soem_enabled_holding_the_pose_with_serials_from_their_objects(tmp_path, monkeypatch):
    from plugwork.app.netns import EMULATOR_RET_US, emulated_link, skip_reason
    from plugwork.bus.standard import cia402 as P
    from plugwork.bus.master import soem as S
    from plugwork.bus.master.soem import SoemBackend
    from plugwork.bus.master.drive import cia402_expectation
    from plugwork.control import PAPER_STACK
    from plugwork.runtime import ControllerPlugin, Runtime

    if skip_reason():
        pytest.skip(skip_reason())
    out = tmp_path / "catalog"
    assert main(["catalog", "import", "--format", "esi", str(ESI), "--mapping", str(MAPPING), "--out", str(out)]) == 0
    catalog = load_catalog([out])
    monkeypatch.setitem(S.SOEM_TIMEOUTS, "ret", EMULATOR_RET_US)
    with emulated_link("--assembly", str(_arm(tmp_path)), "--plant", "mujoco", "--lockstep", catalog=(str(out),)) as link:
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000, expect=cia402_expectation(catalog), watchdog_ms=250)
        try:
            rt = Runtime(backend, catalog, [ControllerPlugin(PAPER_STACK)], watch_hz=20).start()
            for _ in range(5000):
                if not rt.holding and all(j.state == P.ENABLED for j in backend.joints):
                    break
                rt.cycle()
            assert not rt.holding and len(backend.joints) == 4, rt.hold_reason
            xd1 = [s for s in backend._snapshot.slaves if s.vendor_id == VENDOR]
            assert len(xd1) == 2 and all(s.serial for s in xd1)  # their SII says 0: from 0x1018:04
            assert [m.description.name for m in rt.robot.modules.modules].count("elbow_xd1") == 2
            rt.run(0.3)
            assert link.send("mark") == "ok"
            rt.run(1.0)
            held = json.loads(link.send("motion"))
            assert held["tip_mm"] < 1.0 and held["holding"] == [], held
        finally:
            rt.stop()
            backend.close()


@pytest.mark.slow
def test_a_drive_that_answers_complete_access_wrongly_and_one_without_any_serial(tmp_path, monkeypatch, caplog):
    """Two commercial faults on the imported XD1-40s: their firmware advertises SDO complete
    access and answers it with a wrong frame (SOEM's own mapping read fails on it), and slave 7
    has no serial in its SII nor in 0x1018:04. The robot runs; each is said once; the module
    store keeps nothing of the unit without identity."""
    import logging

    import pysoem

    from plugwork.app.netns import EMULATOR_RET_US, emulated_link, skip_reason
    from plugwork.bus.master import soem as S
    from plugwork.bus.master.sdo import Bus
    from plugwork.bus.master.soem import SoemBackend
    from plugwork.bus.snapshot import is_anonymous
    from plugwork.bus.master.drive import cia402_expectation
    from plugwork.control import PAPER_STACK
    from plugwork.runtime import ControllerPlugin, HistoryPlugin, Runtime
    from plugwork.store import ModuleStore

    if skip_reason():
        pytest.skip(skip_reason())
    out = tmp_path / "catalog"
    assert main(["catalog", "import", "--format", "esi", str(ESI), "--mapping", str(MAPPING), "--out", str(out)]) == 0
    catalog = load_catalog([out])
    monkeypatch.setitem(S.SOEM_TIMEOUTS, "ret", EMULATOR_RET_US)
    with emulated_link("--assembly", str(_arm(tmp_path)), catalog=(str(out),)) as link, caplog.at_level(logging.WARNING):
        for command in ("device 5 broken-complete-access", "device 7 broken-complete-access", "no-serial 7"):
            assert link.send(command) == "ok"
        with Bus(link.iface) as bus:  # SOEM alone: the mapping read gets an unexpected frame
            with pytest.raises(pysoem.ConfigMapError) as e:
                bus.master.config_map()
            assert {x.slave_pos for x in e.value.error_list if isinstance(x, pysoem.PacketError)} == {5, 7}
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000, expect=cia402_expectation(catalog), watchdog_ms=250)
        store = ModuleStore(tmp_path / "modules.sqlite")
        try:
            rt = Runtime(backend, catalog, [ControllerPlugin(PAPER_STACK), HistoryPlugin(store)], store=store).start()
            assert rt.robot.dof == 4 and len(backend.joints) == 4
            assert [(s.position, is_anonymous(s.serial)) for s in backend._snapshot.slaves if s.vendor_id == VENDOR] == [
                (5, False), (7, True)]
            backend._restart()  # enumerated again: nothing said twice
            rt.run(0.3)
        finally:
            rt.stop()
            backend.close()
    said = [r.message for r in caplog.records if r.levelno >= logging.WARNING]
    for position in (5, 7):
        assert sum(f"slave {position} (elbow_xd1) advertises SDO complete access and answers it with an unexpected frame"
                   in m for m in said) == 1, said
    assert sum("slave 7 (elbow_xd1) has no unit serial (0 in its SII and in 0x1018:04)" in m for m in said) == 1, said
    kept = {u.serial for u in store.units()}
    assert 1005 in kept and not any(is_anonymous(s) for s in kept), kept


def test_meshes_the_mapping_names_are_found_beside_it_and_copied(tmp_path):
    """An ESI file says nothing of shapes: the mapping's bodies may name meshes, by a path
    beside the mapping file (or package://, model://); they are copied into the catalog, and
    one that is missing is named by the mapping's file and entry."""
    import struct

    from plugwork.catalog import load_catalog

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    stl = b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12f", 0, 0, 1, 0, 0, 0, 0.05, 0, 0, 0, 0.05, 0) + b"\0\0"
    (meshes / "xd1_proximal.stl").write_bytes(stl)

    def with_mesh(modules):
        modules["XD1-40"]["bodies"][0]["visual"] = [{"shape": {"mesh": "meshes/xd1_proximal.stl"}}]

    mapping = _mapping(tmp_path, with_mesh)
    out = tmp_path / "catalog"
    assert main(["catalog", "import", "--format", "esi", str(ESI), "--mapping", str(mapping), "--out", str(out)]) == 0
    copied = out / "meshes" / "elbow_xd1" / "xd1_proximal.stl"
    assert copied.read_bytes() == stl
    elbow = load_catalog([out]).by_name("elbow_xd1")
    assert elbow.bodies[0].visual[0].shape.mesh.endswith("meshes/elbow_xd1/xd1_proximal.stl")
    (meshes / "xd1_proximal.stl").unlink()
    with pytest.raises(CatalogError, match=r"mapping.yaml: modules.XD1-40: bodies.0.visual.0.shape.mesh: .*no such file"):
        import_modules("esi", [ESI], Mapping.load(mapping))
