"""`plugwork demo` end to end, in its reduced form."""

import json

import pytest

from plugwork.app.cli import main
from plugwork.app.netns import skip_reason


@pytest.mark.slow
def test_quick_demo_replays_the_paper(tmp_path, capsys):
    assert main(["demo", "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:3] == ["configuration", "model", "DOF"]
    assert lines[2].startswith("4-DOF arm, sheet 1") and lines[3].startswith("5-DOF arm, sheet 2")
    assert lines[6].startswith("refused: 4-DOF arm on sheet 2: the 4-DOF robot cannot reach")
    report = json.loads((tmp_path / "report.json").read_text())
    assert [(r["dof"], r["identified"]) for r in report["runs"]] == [(4, False), (5, False), (4, True), (5, True)]
    assert set(report["runs"][0]) == {"config", "identified", "dof", "discovery_ms", "model_ms", "reshape_ms",
                                      "max_xy_error_mm", "rms_xy_error_mm", "plot"}
    # in the realistic world (the default) the drawings' integral term takes out most of what
    # friction holds back (measured: catalog 0.97 / 2.27 mm, identified 0.96 / 0.80 mm; before
    # the term 2.16 / 4.82 and 1.85 / 3.82), and the identified model draws the 5-DOF sheet
    # better still (friction compensated, inertias and torque gains right): 0.35 x the
    # catalog's maximum, 0.44 x its RMS; on the 4-DOF sheet the two are alike
    assert report["plant"] == {"profile": "realistic", "overrides": {}, "drive_loop": False}
    nominal, identified = report["runs"][:2], report["runs"][2:]
    for a, b in zip(nominal, identified):
        assert b["max_xy_error_mm"] < 1.5 and b["rms_xy_error_mm"] <= 1.15 * a["rms_xy_error_mm"], (a, b)
    assert identified[1]["max_xy_error_mm"] < 0.6 * nominal[1]["max_xy_error_mm"], (nominal[1], identified[1])
    assert identified[1]["rms_xy_error_mm"] < 0.75 * nominal[1]["rms_xy_error_mm"], (nominal[1], identified[1])
    ident = report["identification"]
    assert all(a * 3 <= b for a, b in zip(ident["rms_after_nm"], ident["rms_before_nm"]))
    assert ident["outcome"] == "improved" and ident["filter_hz"] == 10.0 and ident["actuators"]["delay_cycles"] >= 1
    assert set(ident["friction_laws"]) == {"A_m1_joint", "A_m2_joint", "A_m4_joint", "A_m6_joint", "A_m7_joint"}
    # teaching with noisy encoders: each point recorded within 1 mm of the pen's true tip
    assert report["teaching"]["points"] == 6 and report["teaching"]["max_error_mm"] < 1.0
    assert (tmp_path / ident["store"]).is_file()
    for r in report["runs"]:
        assert 0 < r["rms_xy_error_mm"] <= r["max_xy_error_mm"] < 5.0
        assert r["discovery_ms"] + r["model_ms"] + r["reshape_ms"] < 50
        assert (tmp_path / r["plot"]).read_bytes()[:4] == b"\x89PNG"
    assert report["refusals"][0]["joint_motion_rad"] == 0.0
    assert report["model_error"]["mass"] == 0.05
    for folder in report["models"]:
        names = sorted(p.name for p in (tmp_path / "models" / folder.split("/")[-1]).iterdir())
        assert {"robot.urdf", "robot.srdf", "robot.mjcf.xml"} <= set(names)
    # the run is recorded by default, and the recording alone gives the same drawings
    from plugwork.record.replay import read_recording

    rec = report["recording"]
    assert rec["path"] == str(tmp_path / "run.mcap") and rec["lost_cycles"] == 0 and rec["stopped"] == ""
    replay = read_recording(tmp_path / "run.mcap")
    assert replay.complete and replay.cycle_gaps == 0 and replay.cycles == rec["cycles"]
    assert [dof for _, dof in replay.models] == [4, 5, 5, 4, 5]  # start, plug, identified, unplug, plug
    assert len(replay.drawings) == 4
    for run, drawing in zip(report["runs"], replay.drawings):  # base-frame x-y against the sheet's: within 0.1 mm
        assert abs(drawing.errors_mm().max() - run["max_xy_error_mm"]) < 0.1, (run, drawing.errors_mm().max())


@pytest.mark.slow
@pytest.mark.skipif(bool(skip_reason()), reason=skip_reason() or "")
def test_the_demo_runs_over_soem_on_cia402_drives(tmp_path, capsys):
    """`plugwork demo --over-soem`: the same experiment on arm4_cia402 behind SOEM and the ESC
    emulator: taught, drawn, refused, a CiA 402 joint hot-plugged and configured, identified
    (measured: 1.12 / 2.29 mm with the catalog, 1.05 / 1.24 mm identified, as on the
    virtual bus within 0.1-0.5 mm)."""
    assert main(["demo", "--quick", "--over-soem", "--no-record", "--json", "--out", str(tmp_path)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [(r["dof"], r["identified"]) for r in report["runs"]] == [(4, False), (5, False), (4, True), (5, True)]
    for r in report["runs"]:
        assert r["max_xy_error_mm"] < 3.0, r
    assert report["refusals"][0]["joint_motion_rad"] == 0.0
    assert report["identification"]["outcome"] == "improved"
    assert report["teaching"]["max_error_mm"] < 1.0
    assert [m.rsplit("/", 1)[-1] for m in report["models"]] == ["v001_4dof", "v002_5dof", "v003_5dof", "v004_4dof",
                                                                  "v005_5dof"]
    network = json.loads((tmp_path / "models" / "v002_5dof" / "network.json").read_text())
    kinds = [s["module_type"] for s in network["slaves"]]
    assert kinds.count("joint_elbow_m_cia402") == 3 and "joint_straight_l_cia402" in kinds  # the plugged one too
