"""The plugwork command line."""

import json
import subprocess
import sys

import pytest

from conftest import EXAMPLES
from plugwork.app.cli import main
from plugwork.examples import FOLDER


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_examples_lists_one_name_per_line(capsys):
    code, out, _ = run(capsys, "examples")
    assert code == 0 and out.split() == EXAMPLES
    assert {"arm4_pen", "arm5_pen", "arm7_gripper", "two_arms", "hub_tree"} <= set(EXAMPLES)


def test_snapshot_then_topology(capsys, tmp_path):
    code, out, _ = run(capsys, "snapshot", "--bus", f"virtual:{FOLDER / 'two_arms.yaml'}")
    assert code == 0
    path = tmp_path / "snap.json"
    path.write_text(out)
    code, out, _ = run(capsys, "topology", str(path), "--json")
    rows = json.loads(out)["slaves"]
    assert rows[0] == {"position": 1, "parent": 0, "parent_port": None}
    assert rows[1] == {"position": 2, "parent": 1, "parent_port": 3}  # ESC 1 of the base, behind port 3
    assert rows[2] == {"position": 3, "parent": 1, "parent_port": 1}  # chain A on branch_1 (port 1)
    assert len(rows) == 14


@pytest.mark.parametrize("source", [("--example", "hub_tree"), ("--bus", f"virtual:{FOLDER / 'hub_tree.yaml'}")])
def test_discover_writes_the_three_files(capsys, tmp_path, source):
    code, out, _ = run(capsys, "discover", *source, "--out", str(tmp_path))
    assert code == 0
    files = ["network.json", "robot.mjcf.xml", "robot.srdf", "robot.urdf"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["current", "v0001"]
    assert sorted(p.name for p in (tmp_path / "v0001").iterdir()) == files  # one complete version
    assert (tmp_path / "current").resolve() == tmp_path / "v0001"
    # discovering again makes a new version current and leaves the first as it was
    first = {f: (tmp_path / "v0001" / f).read_bytes() for f in files}
    assert run(capsys, "discover", *source, "--out", str(tmp_path))[0] == 0
    assert (tmp_path / "current").resolve() == tmp_path / "v0002"
    assert {f: (tmp_path / "v0001" / f).read_bytes() for f in files} == first
    tmp_path = tmp_path / "current"
    assert "4 DOF, 2 chain(s)" in out and "chain A2" in out and "mass 26.00 kg" in out
    net = json.loads((tmp_path / "network.json").read_text())
    hub = next(s for s in net["slaves"] if s["module_type"] == "hub")
    assert hub["identifier"] == {"type": "hub", "id": 1, "size": "medium", "revision": 1}
    assert hub["open_ports"] == [0, 2, 3]


def test_discover_from_saved_snapshot_equals_virtual_bus(capsys, tmp_path):
    run(capsys, "discover", "--example", "arm7_gripper", "--out", str(tmp_path / "a"))
    _, out, _ = run(capsys, "snapshot", "--example", "arm7_gripper")
    (tmp_path / "s.json").write_text(out)
    run(capsys, "discover", "--snapshot", str(tmp_path / "s.json"), "--out", str(tmp_path / "b"))
    for f in ("robot.urdf", "robot.srdf", "robot.mjcf.xml", "network.json"):
        assert (tmp_path / "a" / "current" / f).read_bytes() == (tmp_path / "b" / "current" / f).read_bytes()


def test_bad_snapshot_is_an_error_and_writes_nothing(capsys, tmp_path):
    snap = json.loads(run(capsys, "snapshot", "--example", "arm4_pen")[1])
    snap["slaves"][3]["product_code"] = 0x01090301  # unknown joint id 9
    (tmp_path / "bad.json").write_text(json.dumps(snap))
    out_dir = tmp_path / "out"
    code, _, err = run(capsys, "discover", "--snapshot", str(tmp_path / "bad.json"), "--out", str(out_dir))
    assert code == 2
    assert "plugwork: error: slave 4: unknown module joint id=9" in err
    assert not out_dir.exists() or not any(out_dir.iterdir())


def test_unknown_bus_kind(capsys, tmp_path):
    code, _, err = run(capsys, "discover", "--bus", "can:0", "--out", str(tmp_path))
    assert code == 2 and "expected virtual:ASSEMBLY.yaml" in err


def test_console_script_runs_as_a_process(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "plugwork", "discover", "--example", "arm4_pen", "--out", str(tmp_path)],
        capture_output=True, text=True, check=True,
    )
    assert "4 DOF" in result.stdout and (tmp_path / "current" / "robot.urdf").is_file()


def test_sim_prints_figures_and_plots(capsys, tmp_path):
    png = tmp_path / "track.png"
    code, out, _ = run(capsys, "sim", "--example", "arm5_pen", "--offset=-0.03,0.0,-0.02", "--duration", "1.2",
                       "--no-friction", "--plant", "ideal", "--plot", str(png), "--json")
    figures = json.loads(out)
    assert code == 0 and png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    assert {"final_error_m", "max_error_m", "step_us_median", "step_us_p99", "real_time_factor", "fallbacks"} <= set(figures)
    assert figures["dof"] == 5 and figures["final_error_m"] < 1e-3 and figures["fallbacks"] == 0


def test_sim_rejects_a_malformed_target(capsys):
    code, _, err = run(capsys, "sim", "--example", "arm4_pen", "--target", "1,2", "--duration", "0.1")
    assert code == 2 and "--target: expected 3 or 6 comma-separated numbers" in err


def test_discover_imports_neither_numba_nor_mujoco(tmp_path):
    """A command imports what it needs: listing the benchmarks' names in the parser must not
    import what they measure (the controller's numba kernels, MuJoCo, matplotlib)."""
    import subprocess
    import sys

    code = ("import sys; from plugwork.app.cli import main; "
            "assert main(['discover', '--example', 'arm5_pen', '--out', sys.argv[1]]) == 0; "
            "print(sorted(m for m in ('numba', 'mujoco', 'matplotlib', 'plugwork.control') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
    assert (tmp_path / "current" / "robot.urdf").is_file()


def test_version_and_json_on_every_command_that_prints_data(capsys, tmp_path):
    import plugwork

    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.strip() == f"plugwork {plugwork.__version__}"
    code, out, _ = run(capsys, "examples", "--json")
    assert code == 0 and json.loads(out) == EXAMPLES
    code, out, _ = run(capsys, "catalog", "--json")
    modules = json.loads(out)
    assert code == 0 and len(modules) == 14 and {"base_single", "pen_tool", "hub", "joint_elbow_m_cia402"} <= {m["name"] for m in modules}
    assert all(isinstance(m["product_code"], int) and m["source"] for m in modules)
    code, out, _ = run(capsys, "discover", "--example", "two_arms", "--out", str(tmp_path), "--json")
    robot = json.loads(out)
    assert code == 0 and robot["dof"] == 8 and [c["name"] for c in robot["chains"]] == ["A", "B"]
    assert robot["joints"] == json.loads((tmp_path / "current" / "network.json").read_text())["joints"]


def test_network_json_maps_every_joint_to_its_unit(capsys, tmp_path):
    """A joint's name follows its depth in the tree; network.json says which physical unit
    (serial) each name is now, so a name never silently moves to another module."""
    code, _, _ = run(capsys, "discover", "--example", "arm5_pen", "--out", str(tmp_path))
    net = json.loads((tmp_path / "current" / "network.json").read_text())
    joints = net["joints"]
    assert code == 0 and [j["name"] for j in joints] == ["A_m1_joint", "A_m2_joint", "A_m4_joint", "A_m6_joint", "A_m7_joint"]
    serial_of_slave = {s["module"]: s["serial"] for s in net["slaves"]}
    assert all(j["serial"] == serial_of_slave[j["module"]] for j in joints)
    assert len({j["serial"] for j in joints}) == len(joints)
