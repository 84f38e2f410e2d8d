"""Hostile and careless input: every mistake ends in `plugwork: error: …` naming the place,
exit code 2, no traceback, and no file changed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from plugwork.app.cli import main
from plugwork.catalog.library import DEFAULT_DIR
from plugwork.examples import FOLDER

ARM4 = FOLDER / "arm4_pen.yaml"


def files_under(root: Path) -> dict[str, object]:
    """Every file and link under root, with its content: a fingerprint of 'nothing changed'."""
    out: dict[str, object] = {}
    for p in sorted(root.rglob("*")):
        key = str(p.relative_to(root))
        if p.is_symlink():
            out[key] = ("link", os.readlink(p))
        elif p.is_file():
            out[key] = p.read_bytes()
        else:
            out[key] = "dir"
    return out


def assembly_with(tmp: Path, change) -> str:
    data = yaml.safe_load(ARM4.read_text())
    change(data["modules"])
    path = tmp / "asm.yaml"
    path.write_text(yaml.safe_dump(data))
    return f"virtual:{path}"


def snapshot_with(tmp: Path, change, capsys=None) -> str:
    from plugwork.bus.backends import read_assembly
    from plugwork.catalog import load_catalog
    from plugwork.examples import load_example

    snap = json.loads(read_assembly(load_example("arm4_pen"), load_catalog()).snapshot.to_json())
    change(snap["slaves"])
    path = tmp / "snap.json"
    path.write_text(json.dumps(snap))
    return str(path)


def catalog_with(tmp: Path, module: str, change, extra_files=()) -> str:
    folder = tmp / "cat"
    folder.mkdir(exist_ok=True)
    data = yaml.safe_load((DEFAULT_DIR / f"{module}.yaml").read_text())
    change(data)
    (folder / f"{module}.yaml").write_text(yaml.safe_dump(data))
    return str(folder)


def svg(tmp: Path, text: str) -> str:
    path = tmp / "d.svg"
    path.write_text(text)
    return str(path)


def chain_assembly(tmp: Path, n: int, module: str = "link_straight") -> str:
    mods = [{"name": "b", "module": "base_single"}]
    parent, conn = "b", "branch_1"
    for i in range(n):
        mods.append({"name": f"u{i}", "module": module, "parent": parent, "connector": conn})
        parent, conn = f"u{i}", "output"
    path = tmp / f"chain{n}.yaml"
    path.write_text(yaml.safe_dump({"name": f"chain{n}", "modules": mods}))
    return str(path)


def _set(path: list, value):
    def change(data):
        for key in path[:-1]:
            data = data[key]
        data[path[-1]] = value
    return change


def _in_file(text: str):
    def make(tmp: Path) -> str:
        p = tmp / "file"
        p.write_text(text)
        return str(p)
    return make


SIM = ["sim", "--example", "arm4_pen", "--offset=0,0,-0.01"]
RUN = ["run", "--example", "arm4_pen", "--duration", "1"]
PLUG = "joint_straight_m:base.branch_2"

# (id, argv builder taking the tmp folder, text the message must hold)
CASES = [
    # serial numbers are identities
    ("snapshot-serial-other-identity", lambda t: ["discover", "--snapshot", snapshot_with(t, _set([2, "serial"], 1002)), "--out", f"{t}/o"],
     "slaves 2 and 3 have the same unit serial 1002"),
    ("snapshot-serial-two-modules", lambda t: ["discover", "--snapshot", snapshot_with(t, lambda s: s[5].update(serial=s[3]["serial"])), "--out", f"{t}/o"],
     "slaves 4 and 6: two modules (link_straight, link_straight) report the same unit serial 1004"),
    ("assembly-serial", lambda t: ["discover", "--bus", assembly_with(t, lambda m: (m[1].update(serial=77), m[3].update(serial=77))), "--out", f"{t}/o"],
     "modules.3 (upper_link) and modules.1 (yaw) have the same unit serial 77"),
    ("assembly-default-serial-clash", lambda t: ["discover", "--bus", assembly_with(t, lambda m: m[3].update(serial=1002)), "--out", f"{t}/o"],
     "have the same unit serial 1002"),
    # bounded resources
    ("too-many-slaves", lambda t: ["topology", snapshot_with(t, lambda s: s.extend(dict(s[-1], position=i) for i in range(len(s) + 1, 65537)))],
     "at most 65535"),
    ("model-memory", lambda t: ["--max-model-mb", "1", "discover", "--example", "arm7_gripper", "--out", f"{t}/o"],
     "a 7-DOF robot needs about"),
    ("deep-chain", lambda t: ["discover", "--bus", f"virtual:{chain_assembly(t, 450)}", "--out", f"{t}/o"],
     "bodies deep below the base; plugwork builds trees up to 400"),
    # every number finite and in range
    ("catalog-mass-nan", lambda t: ["--catalog", catalog_with(t, "joint_straight_m", _set(["bodies", 0, "mass"], float("nan"))), "catalog"],
     "joint_straight_m.yaml: bodies.0.mass"),
    ("catalog-com-inf", lambda t: ["--catalog", catalog_with(t, "link_straight", _set(["bodies", 0, "com", 2], float("inf"))), "catalog"],
     "link_straight.yaml: bodies.0.com.2"),
    ("catalog-inertia-nan", lambda t: ["--catalog", catalog_with(t, "hub", _set(["bodies", 0, "inertia", "ixx"], float("nan"))), "catalog"],
     "hub.yaml: bodies.0.inertia.ixx"),
    ("catalog-pose-inf", lambda t: ["--catalog", catalog_with(t, "joint_straight_m", _set(["connectors", 1, "pose", "xyz", 0], float("inf"))), "catalog"],
     "joint_straight_m.yaml: connectors.1.pose.xyz.0"),
    ("catalog-limit-inf", lambda t: ["--catalog", catalog_with(t, "joint_straight_m", _set(["joint", "limits", "upper"], float("inf"))), "catalog"],
     "joint_straight_m.yaml: joint.limits.upper"),
    ("catalog-home-outside", lambda t: ["--catalog", catalog_with(t, "joint_elbow_m", _set(["joint", "home"], 3.0)), "catalog"],
     "joint_elbow_m.yaml: joint: home 3.0 is outside the limits"),
    ("catalog-mesh-missing", lambda t: ["--catalog", catalog_with(t, "hub", _set(["bodies", 0, "visual", 0, "shape"], {"mesh": "nowhere.stl"})), "catalog"],
     "hub.yaml: bodies.0.visual.0.shape.mesh: no such file"),
    ("assembly-omega-nan", lambda t: ["discover", "--bus", assembly_with(t, lambda m: m[2].update(omega_deg=float("nan"))), "--out", f"{t}/o"],
     "modules.2.omega_deg"),
    ("mounts-nan", lambda t: ["discover", "--example", "arm4_pen", "--mounts", _in_file("1003: .nan\n")(t), "--out", f"{t}/o"],
     "serial 1003: omega_deg must be a finite number"),
    ("mounts-not-a-mapping", lambda t: ["discover", "--example", "arm4_pen", "--mounts", _in_file("- 1\n- 2\n")(t), "--out", f"{t}/o"],
     "expected a mapping 'serial: omega_deg'"),
    ("sim-target-nan", lambda t: ["sim", "--example", "arm4_pen", "--target", "nan,0,0.5"], "--target: every value must be a finite"),
    ("sim-target-out-of-reach", lambda t: ["sim", "--example", "arm4_pen", "--target", "3,0,0.5"], "cannot move ee_A to (3000, 0, 500) mm"),
    ("sim-duration-zero", lambda t: [*SIM, "--duration", "0"], "argument --duration: must be > 0"),
    ("sim-duration-negative", lambda t: [*SIM, "--duration", "-1"], "argument --duration: must be > 0"),
    ("sim-duration-nan", lambda t: [*SIM, "--duration", "nan"], "argument --duration: expected a finite number"),
    ("sim-duration-below-a-cycle", lambda t: [*SIM, "--duration", "0.05", "--rate", "10"], "--duration 0.05: shorter than one cycle"),
    ("sim-rate-zero", lambda t: [*SIM, "--rate", "0"], "argument --rate: must be within [10, 10000]"),
    ("sim-frame-unknown", lambda t: [*SIM, "--frame", "ee_Z"], "--frame ee_Z: not a task frame of this robot; its task frames: ee_A"),
    ("run-duration-nan", lambda t: ["run", "--example", "arm4_pen", "--duration", "nan"], "argument --duration"),
    ("run-rate-zero", lambda t: [*RUN, "--rate", "0"], "argument --rate"),
    ("run-watch-zero", lambda t: [*RUN, "--watch-hz", "0"], "argument --watch-hz: must be within [0.01, 10000]"),
    ("run-watch-above-rate", lambda t: [*RUN, "--watch-hz", "5000", "--rate", "1000"], "--watch-hz 5000: the bus cannot be polled faster"),
    ("event-connector-in-use", lambda t: [*RUN, "--event", "0.5:plug:side:joint_straight_m:base.branch_1"],
     "--event at 0.5 s (plug side joint_straight_m base branch_1): "),
    ("event-repeated-label", lambda t: [*RUN, "--event", f"0.5:plug:yaw:{PLUG}"], "module labels repeat: ['yaw']"),
    ("event-unknown-parent", lambda t: [*RUN, "--event", "0.5:plug:side:joint_straight_m:nobody.output"], "parent 'nobody' must be listed before it"),
    ("event-unknown-module", lambda t: [*RUN, "--event", "0.5:plug:side:warp_drive:base.branch_2"], "no module named 'warp_drive'"),
    ("event-time-inf", lambda t: [*RUN, "--event", f"inf:plug:side:{PLUG}"], "time inf is outside the run"),
    ("event-time-nan", lambda t: [*RUN, "--event", f"nan:plug:side:{PLUG}"], "time nan is outside the run"),
    ("event-after-duration", lambda t: [*RUN, "--event", f"1.5:plug:side:{PLUG}"], "time 1.5 is outside the run (0 to --duration 1 s)"),
    ("event-malformed", lambda t: [*RUN, "--event", "soon:plug"], "expected T:plug:LABEL:MODULE:PARENT.CONNECTOR"),
    ("svg-empty", lambda t: ["drawing", svg(t, "")], "d.svg: cannot read the SVG"),
    ("svg-not-xml", lambda t: ["drawing", svg(t, "this is not <svg")], "d.svg: cannot read the SVG"),
    ("svg-no-path", lambda t: ["drawing", svg(t, '<svg xmlns="http://www.w3.org/2000/svg"></svg>')], "d.svg: no drawable path"),
    ("svg-huge-coordinate", lambda t: ["drawing", svg(t, '<svg xmlns="http://www.w3.org/2000/svg"><path d="M 0 0 L 1e300 5"/></svg>')],
     "d.svg: a path coordinate is not finite or beyond"),
    ("svg-missing", lambda t: ["drawing", f"{t}/none.svg"], "none.svg: cannot read the SVG: No such file"),
    # output paths
    ("out-is-a-file", lambda t: ["discover", "--example", "arm4_pen", "--out", _in_file("x")(t)], "exists and is not a folder"),
    ("out-under-a-file", lambda t: ["discover", "--example", "arm4_pen", "--out", f"{_in_file('x')(t)}/sub"], "exists and is not a folder"),
    ("run-out-is-a-file", lambda t: [*RUN, "--out", _in_file("x")(t)], "exists and is not a folder"),
    ("plot-missing-folder", lambda t: [*SIM, "--plot", f"{t}/nowhere/p.png"], "--plot"),
    ("plot-unknown-extension", lambda t: [*SIM, "--plot", f"{t}/p.xyz"], "the file name must end in one of .png"),
    ("plot-a-folder", lambda t: [*SIM, "--plot", str(t)], "is a folder; give a file name"),
    ("name-with-markup", lambda t: ["discover", "--example", "arm4_pen", "--name", 'a"&<b', "--out", f"{t}/o"], "argument --name"),
    ("unknown-bus", lambda t: ["discover", "--bus", "can:0", "--out", f"{t}/o"], "expected virtual:ASSEMBLY.yaml or soem:IFNAME"),
]


@pytest.mark.parametrize("make, expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_mistake_is_one_clear_error_and_changes_nothing(capsys, tmp_path, make, expected):
    argv = make(tmp_path)
    before = files_under(tmp_path)
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert err.startswith("plugwork: error: ") and expected in err, err
    assert "Traceback" not in err + out
    assert files_under(tmp_path) == before


def test_read_only_output_folder(capsys, tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    if os.geteuid() == 0:  # root ignores permission bits: a read-only file system does not
        if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(folder)]).returncode != 0:
            pytest.skip("cannot mount a read-only tmpfs here")
    else:
        folder.chmod(0o555)
    try:
        code = main(["discover", "--example", "arm4_pen", "--out", str(folder)])
        err = capsys.readouterr().err
        assert code == 2 and f"output folder {folder}: not writable" in err and "Traceback" not in err
        assert not any(folder.iterdir())
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(folder)])
        folder.chmod(0o755)


def test_plot_writes_exactly_the_path_it_reports(capsys, tmp_path):
    path = tmp_path / "track.pdf"
    code = main([*SIM, "--duration", "0.05", "--plot", str(path)])
    out = capsys.readouterr().out
    assert code == 0 and f"wrote {path}\n" in out
    assert path.read_bytes()[:5] == b"%PDF-" and sorted(p.name for p in tmp_path.iterdir()) == ["track.pdf"]


def test_a_run_cut_short_says_so(capsys):
    code = main([*SIM, "--offset=0,0,-0.05", "--duration", "0.1", "--json"])
    figures = json.loads(capsys.readouterr().out)
    assert code == 0 and figures["completed"] is False and figures["final_error_m"] is None
    assert figures["simulated_s"] < figures["move_s"] and figures["error_at_end_m"] > 0.005
    code = main([*SIM, "--offset=0,0,-0.05", "--duration", "0.1"])
    assert "CUT SHORT: the run ended 0.10 s into a" in capsys.readouterr().out


def test_internal_failure_is_one_line_with_the_log(capsys, monkeypatch):
    import plugwork.app.cli as cli

    def broken(args):
        raise RuntimeError("a defect")

    monkeypatch.setattr(cli, "cmd_examples", broken)
    code = main(["examples"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "plugwork: internal error: RuntimeError: a defect" in err
    log = Path(err.split("traceback in ")[1].split(";")[0])
    assert "Traceback" in log.read_text() and "a defect" in log.read_text()
    log.unlink()


def test_a_closed_pipe_ends_quietly():
    p = subprocess.Popen([sys.executable, "-m", "plugwork", "catalog"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.read(1)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and err == ""


def test_discover_files_have_ordinary_permissions(capsys, tmp_path):
    old = os.umask(0o022)
    try:
        assert main(["discover", "--example", "arm4_pen", "--out", str(tmp_path)]) == 0
    finally:
        os.umask(old)
    for p in (tmp_path / "current").iterdir():
        assert p.stat().st_mode & 0o777 == 0o644, p
    assert (tmp_path / "v0001").stat().st_mode & 0o777 == 0o755


def test_svg_segments_are_read_in_one_pass(tmp_path):
    """Lines keep their end points; curves get a bounded number of samples; runs of joined
    segments make one stroke (the old reader was quadratic in the segment count)."""
    from plugwork.drawing import from_svg

    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 100, size=(3001, 2))
    d = "M {} {} ".format(*pts[0]) + " ".join(f"L {x:.3f} {y:.3f}" for x, y in pts[1:])
    strokes = from_svg(svg(tmp_path, f'<svg xmlns="http://www.w3.org/2000/svg"><path d="{d} M 5 5 Q 50 90 95 5"/></svg>'))
    assert len(strokes) == 2 and len(strokes[0]) == 3001
    np.testing.assert_allclose(strokes[0], np.column_stack((pts[:, 0], -pts[:, 1])), atol=1e-3)
    assert 3 <= len(strokes[1]) <= 65 and strokes[1][-1] == pytest.approx([95, -5])


# --- fuzz: random corruptions and option values through the command line -------------------

from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

FUZZ = settings(max_examples=int(os.environ.get("PLUGWORK_FUZZ_EXAMPLES", 40)), deadline=None, derandomize=os.environ.get("PLUGWORK_FUZZ_RANDOM") is None, suppress_health_check=[HealthCheck.function_scoped_fixture])

VALUES = st.one_of(
    st.integers(-2**40, 2**40), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6),
    st.none(), st.booleans(), st.lists(st.integers(-5, 5), max_size=4), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def _paths(obj, path=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield (*path, k)
            yield from _paths(v, (*path, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield (*path, i)
            yield from _paths(v, (*path, i))


@st.composite
def corrupted(draw, document):
    """A deep copy of `document` with a few random edits: a value replaced or deleted, an
    item duplicated; or None with a cut point, meaning 'truncate the file text'."""
    doc = json.loads(json.dumps(document))
    if draw(st.integers(0, 9)) == 0:
        return None, draw(st.floats(0, 1))
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        action = draw(st.sampled_from(["set", "set", "delete", "duplicate"]))
        if action == "set":
            parent[path[-1]] = draw(VALUES)
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent, list):
            parent.insert(path[-1], json.loads(json.dumps(parent[path[-1]])))
    return doc, None


def _write(path: Path, original: str, doc, cut, dump) -> None:
    path.write_text(original[: int(len(original) * cut)] if doc is None else dump(doc))


def _ends_cleanly(argv, capsys) -> None:
    code = main(argv)
    out, err = capsys.readouterr()
    assert code in (0, 2), err
    assert "Traceback" not in out + err
    if code == 2:
        assert err.startswith("plugwork: error: ")


def _snapshot_doc():
    from plugwork.bus.backends import read_assembly
    from plugwork.catalog import load_catalog
    from plugwork.examples import load_example

    return json.loads(read_assembly(load_example("two_arms"), load_catalog()).snapshot.to_json())


SNAPSHOT_DOC = _snapshot_doc()
ASSEMBLY_DOC = yaml.safe_load((FOLDER / "two_arms.yaml").read_text())
CATALOG_DOCS = {m: yaml.safe_load((DEFAULT_DIR / f"{m}.yaml").read_text()) for m in ("joint_elbow_m", "link_straight", "pen_tool")}


@FUZZ
@given(edit=corrupted(SNAPSHOT_DOC))
def test_fuzz_snapshot(capsys, tmp_path_factory, edit):
    tmp = tmp_path_factory.mktemp("fz")
    _write(tmp / "s.json", json.dumps(SNAPSHOT_DOC), *edit, json.dumps)
    _ends_cleanly(["discover", "--snapshot", str(tmp / "s.json"), "--out", str(tmp / "o")], capsys)
    _ends_cleanly(["topology", str(tmp / "s.json"), "--json"], capsys)


@FUZZ
@given(edit=corrupted(ASSEMBLY_DOC))
def test_fuzz_assembly(capsys, tmp_path_factory, edit):
    tmp = tmp_path_factory.mktemp("fz")
    _write(tmp / "a.yaml", yaml.safe_dump(ASSEMBLY_DOC), *edit, yaml.safe_dump)
    _ends_cleanly(["discover", "--bus", f"virtual:{tmp / 'a.yaml'}", "--out", str(tmp / "o")], capsys)


@FUZZ
@given(module=st.sampled_from(sorted(CATALOG_DOCS)), data=st.data())
def test_fuzz_catalog(capsys, tmp_path_factory, module, data):
    tmp = tmp_path_factory.mktemp("fz")
    (tmp / "cat").mkdir()
    edit = data.draw(corrupted(CATALOG_DOCS[module]))
    _write(tmp / "cat" / f"{module}.yaml", yaml.safe_dump(CATALOG_DOCS[module]), *edit, yaml.safe_dump)
    _ends_cleanly(["--catalog", str(tmp / "cat"), "discover", "--example", "arm4_pen", "--out", str(tmp / "o")], capsys)


SVG_TOKENS = ["M", "L", "C", "Q", "A", "Z", "H", "V", "m", "l", "c", "s", "t", " ", ",", "-", "1", "0.5", "7",
              "1e300", "nan", "inf", "9e9", "0", "1 1", "2 3 4"]


@FUZZ
@given(d=st.lists(st.sampled_from(SVG_TOKENS), max_size=40).map(" ".join),
       wrapper=st.sampled_from(['<svg xmlns="http://www.w3.org/2000/svg"><path d="{}"/></svg>', "<svg><path d='{}'>",
                                '<svg xmlns="http://www.w3.org/2000/svg"><g transform="scale(2)"><path d="{}"/></g></svg>', "{}"]))
def test_fuzz_svg(capsys, tmp_path_factory, d, wrapper):
    tmp = tmp_path_factory.mktemp("fz")
    (tmp / "d.svg").write_text(wrapper.format(d))
    _ends_cleanly(["drawing", str(tmp / "d.svg"), "--json"], capsys)


NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-10**6, 10**6).map(str),
                    st.text(max_size=5), st.sampled_from(["0", "-0", "1e-9", "10", "1e4", "nan", "inf", ""]))


@FUZZ
@given(option=st.sampled_from(["--rate", "--model-error", "--seed", "--frame", "--target", "--offset"]),
       value=st.one_of(NUMBERS, st.lists(NUMBERS, min_size=1, max_size=6).map(",".join)))
def test_fuzz_sim_options(capsys, option, value):
    argv = ["sim", "--example", "arm4_pen", "--duration", "0.02"]
    argv += [f"{option}={value}"] if option in ("--target", "--offset") else ["--offset=0,0,0", f"{option}={value}"]
    _ends_cleanly(argv, capsys)


@FUZZ
@given(option=st.sampled_from(["--rate", "--watch-hz", "--event", "--duration"]),
       value=st.one_of(NUMBERS, st.tuples(NUMBERS, st.sampled_from(["plug", "insert", "unplug", "x"]),
                                          st.sampled_from(["side", "yaw", "a.b"]), st.sampled_from(["joint_straight_m", "hub", "?"]),
                                          st.sampled_from(["base.branch_2", "base.branch_1", "fore_link.output", "x"])).map(":".join)))
def test_fuzz_run_options(capsys, option, value):
    duration = ["--duration", "0.05"] if option != "--duration" else []
    if option == "--duration" and value.strip() not in ("", "nan") and _finite(value) and float(value) > 0.05:
        value = "0.05"  # a valid long run proves nothing more and would take its time
    _ends_cleanly(["run", "--example", "arm4_pen", *duration, f"{option}={value}"], capsys)


def _finite(text: str) -> bool:
    try:
        return np.isfinite(float(text))
    except ValueError:
        return False


# --- bounded resources under an address-space limit ---------------------------------------


def _limited(argv, limit=4 << 30):
    import resource

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    return subprocess.run([sys.executable, "-m", "plugwork", *argv], preexec_fn=cap, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_huge_buses_give_a_model_or_a_clear_refusal_within_4_gb(tmp_path):
    import random

    from plugwork.bus.backends import read_assembly
    from plugwork.assembly.random_trees import random_assembly
    from plugwork.catalog import load_catalog

    catalog = load_catalog()
    chain = chain_assembly(tmp_path, 10_000, "joint_straight_m")
    r = _limited(["discover", "--bus", f"virtual:{chain}", "--out", str(tmp_path / "chain")])
    assert r.returncode == 2 and "plugwork: error: body" in r.stderr and "bodies deep" in r.stderr, r.stderr
    for n, expect_model in ((3000, False), (500, True)):
        snap = tmp_path / f"tree{n}.json"
        snap.write_text(read_assembly(random_assembly(catalog, n, random.Random(0)), catalog).snapshot.to_json())
        r = _limited(["discover", "--snapshot", str(snap), "--out", str(tmp_path / f"o{n}")])
        if expect_model:
            assert r.returncode == 0 and "DOF" in r.stdout, r.stderr
        else:
            assert r.returncode == 2 and "needs about" in r.stderr and "the limit is 1,024 MiB" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr


# --- a model's files change together --------------------------------------------------------


def _read_sets(root: str, started, stop, queue) -> None:
    """Read the published set until told to stop; count mixed sets, misses and versions seen."""
    reads = mixed = missing = 0
    seen: set[str] = set()
    started.set()
    while not stop.is_set():
        reads += 1
        try:
            folder = Path(root, "current").resolve()
            tags = {(folder / name).read_text().split("\n", 1)[0] for name in ("robot.urdf", "robot.srdf", "robot.mjcf.xml", "network.json")}
        except FileNotFoundError:  # a version pruned under the reader
            missing += 1
            continue
        mixed += len(tags) != 1
        seen |= tags
    queue.put((reads, mixed, missing, len(seen)))


def test_readers_never_see_a_mixed_set_while_versions_switch(tmp_path):
    """The writer publishes a fixed number of versions while readers read without pause.

    No clock in it: the readers run until the writer is done, however slow either side is."""
    import multiprocessing as mp

    from plugwork.documents import publish_files

    ctx = mp.get_context("fork")
    queue, stop = ctx.Queue(), ctx.Event()
    publish_files(tmp_path, {n: "v0\n" for n in ("robot.urdf", "robot.srdf", "robot.mjcf.xml", "network.json")})
    readers = []
    for _ in range(2):
        started = ctx.Event()
        readers.append(ctx.Process(target=_read_sets, args=(str(tmp_path), started, stop, queue)))
        readers[-1].start()
        assert started.wait(timeout=60)
    for k in range(1, 201):
        body = "x" * (k % 7) * 1000  # files of different sizes, so a write takes a while
        publish_files(tmp_path, {n: f"v{k}\n{body}" for n in ("robot.urdf", "robot.srdf", "robot.mjcf.xml", "network.json")},
                      keep=20)
    stop.set()
    results = [queue.get(timeout=60) for _ in readers]
    for r in readers:
        r.join(timeout=60)
    assert all(mixed == 0 for _, mixed, _, _ in results), results
    assert all(seen >= 2 for *_, seen in results), f"a reader saw the versions switch too seldom: {results}"
    assert all(missing <= 0.1 * reads for reads, _, missing, _ in results), results
    kept = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("v"))
    assert len(kept) == 20 and (tmp_path / "current").resolve().name == kept[-1]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "staging files left behind"


_WRITER = """
import os
import sys
from pathlib import Path
from plugwork.bus.backends import read_assembly
from plugwork.catalog import load_catalog
from plugwork.documents import next_version_number
from plugwork.examples import load_example
from plugwork.runtime.reconfigure import publish, rebuild
out, catalog = Path(sys.argv[1]), load_catalog()
readings = [read_assembly(load_example(n), catalog) for n in ("arm4_pen", "arm5_pen")]
for r in readings:  # their collision matrices into the cache: each version is then written in milliseconds
    rebuild(r.snapshot, catalog, r.mounts, r.label).robot.disabled_collisions()
print("ready", flush=True)
for _ in sys.stdin:  # a fresh writer for each line, forked from this one (imports and cache done once)
    pid = os.fork()
    if pid == 0:
        print(os.getpid(), flush=True)
        k = 0
        while True:  # one reconfiguration after another, as the runtime makes them, until killed
            r = readings[k % 2]
            k += 1
            publish(rebuild(r.snapshot, catalog, r.mounts, r.label), out, next_version_number(out))
    os.waitpid(pid, 0)
    print("reaped", flush=True)
"""


@pytest.mark.slow
def test_killing_the_writer_at_any_moment_leaves_a_current_version_that_loads(tmp_path, catalog):
    """Kills (SIGKILL, 50 at least) at random moments of back-to-back reconfigurations, each
    followed by a fresh start of the writer in the same folder (forked from one process that
    imported plugwork once: a start costs milliseconds, not the second an import takes)."""
    import os
    import random
    import signal
    import subprocess
    import sys
    import time

    from plugwork.documents import remove_leftovers
    from plugwork.model.versions import check_version

    rng = random.Random(11)
    leftovers = published = kills = 0
    # at least 50 kills, and on until they fell among 50 reconfigurations and some mid-write
    # (a busy machine publishes fewer versions between two kills)
    zygote = subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    assert zygote.stdout.readline().strip() == "ready"
    try:
        while kills < 50 or (kills < 300 and (published <= 50 or leftovers == 0)):
            kills += 1
            zygote.stdin.write("go\n")
            zygote.stdin.flush()
            writer = int(zygote.stdout.readline())
            time.sleep(rng.uniform(0.0, 0.08))
            os.kill(writer, signal.SIGKILL)
            assert zygote.stdout.readline().strip() == "reaped"
            if (tmp_path / "current").exists():
                check_version(tmp_path / "current", catalog)
            published = len([p for p in tmp_path.iterdir() if p.name.startswith("v")])
            leftovers += len(remove_leftovers(tmp_path))
    finally:
        zygote.kill()
        zygote.wait()
    print(f"kills {kills}, versions published {published}, kills mid-write {leftovers}")
    # the kills fell among many reconfigurations (a machine busy enough to publish fewer
    # than 50 in 300 kills still publishes dozens: 48 with the suite and two tests beside it)
    assert published > 25
    assert leftovers > 0  # and some in the middle of writing one
    assert (tmp_path / "current").exists()
