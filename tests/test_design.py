"""The design assistant: task files, the compiled kernels, the search against brute force,
independent checks of what it proposes, the paper's sheets, and workers that agree."""

from __future__ import annotations

import json
import sys

import numpy as np
import pinocchio as pin
import pytest
import yaml

from plugwork.app.cli import main
from plugwork.bench.design import SMALL_TASK, brute_force
from plugwork.bus.backends import read_bus
from plugwork.design import Candidate, Evaluator, Part, load_task, parse_task, search, workers
from plugwork.design.chain import forward, serial_chain, solve_ik, static_torque
from plugwork.errors import TaskError
from plugwork.examples import task_path
from plugwork.model import build_robot
from plugwork.model.ik import AxisIk

SMALL = SMALL_TASK  # a space brute force covers; the optimum has five modules (one robot of five, up to joint zeros)
#: the same with a large elbow too: several distinct robots of five modules
SEVERAL = {**SMALL_TASK, "modules": [*SMALL_TASK["modules"], "joint_elbow_l"]}


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def small():
    return parse_task(SMALL)


@pytest.fixture(scope="module")
def brute(small, catalog):
    return brute_force(small, catalog)


# task files -----------------------------------------------------------------------------
@pytest.mark.parametrize("text, where", [
    ("tool: hammer\npoints: [{xyz: [0.5, 0, 0.2]}]\n", "tool: no module named 'hammer'"),
    ("tool: joint_elbow_m\npoints: [{xyz: [0.5, 0, 0.2]}]\n", "tool: 'joint_elbow_m' is a joint, not an end effector"),
    ("points: []\n", "the task has no points"),
    ("{}\n", "the task has no points"),
    ("points: [{xyz: [.nan, 0, 0.2]}]\n", "points.0.xyz.0: Input should be a finite number"),
    ("points: [{xyz: [0.5, 0, 0.2]}]\npayload_kg: .inf\n", "payload_kg: Input should be a finite number"),
    ("frame: tool\npoints: [{xyz: [0.5, 0, 0.2]}]\n", "frame: Input should be 'world' or 'base'"),
    ("frame: base\nbase: {xyz: [1, 0, 0]}\npoints: [{xyz: [0.5, 0, 0.2]}]\n", "`base` must stay at the origin"),
    ("points: [{xyz: [0.5, 0, 0.2], axis: [0, 0, 0]}]\n", "points.0.axis: a tool axis must be a non-zero direction"),
    ("points: [{xyz: [50, 0, 0.2]}]\n", "points.0.xyz: [50.0, 0.0, 0.2] is more than 20.0 m"),
    ("base: {rpy: [0, 0, 90]}\npoints: [{xyz: [0.5, 0, 0.2]}]\n", "base.rpy: rpy [0.0, 0.0, 90.0] is not in radians"),
    ("regions: [{origin: [0.5, 0, 0.1], x: [0.1, 0, 0], y: [0.2, 0, 0]}]\n", "regions.0: edges x"),
    ("points: [{xyz: [0.5, 0, 0.2]}]\nmodules: [joint_elbow_m, gripper_xl]\n", "modules.1: no module named 'gripper_xl'"),
    ("points: [{xyz: [0.5, 0, 0.2]}]\nobjective: cost\ncosts: {pen_tool: 10}\n", "costs: objective cost needs a price"),
    ("points: [{xyz: [0.5, 0, 0.2]}]\nobjective: speed\n", "objective: Input should be"),
    ("points: [{xyz: [0.5, 0, 0.2]}]\nlimits: {torque_margin: 1.5}\n", "limits.torque_margin"),
    ("points: [{xyz: [0.5, 0, 0.2]}]\nreach: 2\n", "reach: Extra inputs are not permitted"),
    ("branches: [{tool: pen_tool, points: [{xyz: [0.5, 0, 0.2]}]}]\n", "branches: a tree has two branches or more"),
    ("points: [{xyz: [0.5, 0, 0.2]}]\nbranches: [{points: [{xyz: [0.5, 0, 0.2]}]}, {points: [{xyz: [0.5, 0, 0.3]}]}]\n",
     "give tool, payload_kg, points and regions in each branch"),
    ("branches: [{tool: pen_tool}, {points: [{xyz: [0.5, 0, 0.3]}]}]\n", "branches.0: a branch needs `points`"),
    ("branches: [{tool: drill, points: [{xyz: [0.5, 0, 0.2]}]}, {points: [{xyz: [0.5, 0, 0.3]}]}]\n",
     "tool: no module named 'drill'"),
])
def test_a_bad_task_file_is_refused_with_exit_2_naming_file_and_field(capsys, tmp_path, text, where):
    path = tmp_path / "task.yaml"
    path.write_text(text)
    code, out, err = run(capsys, "design", path, "--out", tmp_path / "out")
    assert code == 2, err
    assert str(path) in err and where in err, err
    assert not (tmp_path / "out" / "report.json").exists()


def test_a_region_is_a_grid_with_its_corners(catalog):
    task = parse_task({"regions": [{"origin": [0.4, -0.1, 0.1], "x": [0.2, 0, 0], "y": [0, 0.1, 0], "samples": 18}]})
    xyz, axes, constrained = task.targets()
    assert len(xyz) >= 18 and not constrained.any() and not axes.any()
    for corner in ([0.4, -0.1, 0.1], [0.6, -0.1, 0.1], [0.4, 0.0, 0.1], [0.6, 0.0, 0.1]):
        assert np.min(np.linalg.norm(xyz - corner, axis=1)) < 1e-12


def test_points_in_the_world_frame_are_moved_into_the_base_frame():
    task = parse_task({"base": {"xyz": [1.0, 2.0, 0.5], "rpy": [0, 0, np.pi / 2]},
                       "points": [{"xyz": [1.0, 2.5, 0.7], "axis": [0, 1, 0]}],
                       "obstacles": [{"box": [0.1, 0.1, 0.1], "xyz": [1.0, 3.0, 0.5]}]})
    xyz, axes, _ = task.targets()
    np.testing.assert_allclose(xyz[0], [0.5, 0.0, 0.2], atol=1e-12)
    np.testing.assert_allclose(axes[0], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(task.obstacle_poses()[0][:3, 3], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(task.gravity(), [0, 0, -9.81])


# the compiled kernels -------------------------------------------------------------------
@pytest.mark.parametrize("name", ["arm4_pen", "arm5_pen", "arm7_gripper"])
def test_kernels_agree_with_pinocchio(robots, name):
    robot = robots[name]
    tip = robot.chains[0].tip
    ch = serial_chain(robot, tip)
    model = robot.dynamics.model
    data = model.createData()
    fid = model.getFrameId(tip)
    g = np.array([0.3, -0.2, -9.81])
    model.gravity.linear = g
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(ch.lower, ch.upper)
        pin.framesForwardKinematics(model, data, q)
        _, T = forward(ch.placements, ch.kinds, ch.tcp, q)
        np.testing.assert_allclose(T, data.oMf[fid].homogeneous, atol=1e-12)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        expected = pin.computeGeneralizedGravity(model, data, q) - J[:3].T @ (0.7 * g)
        tau = static_torque(ch.placements, ch.kinds, ch.tcp, ch.masses, ch.levers, q, g, 0.7)
        np.testing.assert_allclose(tau, expected, atol=1e-9)
    model.gravity.linear = np.array([0, 0, -9.81])


def test_the_compiled_ik_meets_both_tolerances_where_pinocchio_checks(robots):
    robot = robots["arm5_pen"]
    ch = serial_chain(robot, robot.chains[0].tip)
    model, data = robot.dynamics.model, robot.dynamics.model.createData()
    fid = model.getFrameId(robot.chains[0].tip)
    for target in ([0.55, 0.05, 0.12], [0.8, -0.05, 0.1], [0.6, 0.2, 0.3]):
        q, e, a, ok = solve_ik(ch.placements, ch.kinds, ch.tcp, ch.lower, ch.upper, ch.home, np.array(target),
                               np.array([0.0, 0.0, -1.0]), False, 200, 1e-4, 1e-3, 1e-3)
        assert ok
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        assert np.linalg.norm(M.translation - target) < 1e-4
        assert M.rotation[:, 2] @ [0, 0, -1] > np.cos(1e-3)
    _, e, _, ok = solve_ik(ch.placements, ch.kinds, ch.tcp, ch.lower, ch.upper, ch.home, np.array([3.0, 0, 0.1]),
                           np.zeros(3), True, 200, 1e-4, 1e-3, 1e-3)
    assert not ok and 1.5 < e < 3.0  # out of reach: the closest it gets, reported


# the search -------------------------------------------------------------------------------
def test_no_candidate_a_bound_rules_out_would_have_met_the_task(brute):
    ruled_out = [e for e, out in brute if out]
    assert len(ruled_out) > 1000  # the bounds do work on this space
    assert not [e.candidate.key for e in ruled_out if e.feasible]


@pytest.mark.parametrize("objective", ["modules", "mass"])
def test_the_exhaustive_search_returns_the_brute_force_top_k(small, catalog, brute, objective):
    task = small.model_copy(update={"objective": objective})
    ev = Evaluator(task, catalog)
    ranked, seen = [], set()  # the brute force's ranking, one per robot (a joint's zero shift is the same robot)
    for e in sorted((e for e, _ in brute if e.feasible),
                    key=lambda e: (ev.objective(e.candidate), e.candidate.size, round(e.mass, 9), e.candidate.key)):
        if ev.space.robot(e.candidate) not in seen:
            seen.add(ev.space.robot(e.candidate))
            ranked.append(e)
    result = search(task, catalog, top=5)
    assert result.method == "exhaustive" and result.exhaustive
    assert [e.candidate.key for e in result.best] == [e.candidate.key for e in ranked[:5]]
    assert [e.objective for e in result.best] == [ev.objective(e.candidate) for e in ranked[:5]]
    assert result.evaluated < 0.2 * len(brute)  # the bounds spared building the rest


def test_the_beam_search_finds_the_optimum_of_the_small_space(small, catalog, brute):
    best = min(e.rank for e, _ in brute if e.feasible)
    result = search(small, catalog, top=5, method="beam")
    assert result.best and result.best[0].objective == best[1]
    assert result.evaluations_to_best < 0.2 * len(brute)


def test_cost_and_torque_margin_objectives_rank_by_what_they_say(small, catalog):
    prices = {"base_single": 100, "pen_tool": 10, "joint_elbow_m": 30, "joint_straight_m": 50, "link_straight": 1}
    by_cost = search(small.model_copy(update={"objective": "cost", "costs": prices}), catalog, top=3)
    costs = [sum(prices[m.module] for m in e.candidate.assembly(catalog).modules) for e in by_cost.best]
    assert costs == sorted(costs) and by_cost.best[0].objective == costs[0]
    by_torque = search(small.model_copy(update={"objective": "torque_margin"}), catalog, top=3, budget=3000)
    worst = [max(e.torque_ratio) for e in by_torque.best]
    assert worst == sorted(worst) and by_torque.best[0].objective == pytest.approx(worst[0])


def check_independently(path, task, catalog):
    """Discover an assembly file through the virtual bus and check every point with
    model.ik.AxisIk on Pinocchio: 1 mm, 1°, inside the limits, static torque within the
    margin. A tree's branch is checked on the chain that holds its tool."""
    reading = read_bus(f"virtual:{path}", catalog)
    robot = build_robot(reading.snapshot, catalog, mounts=reading.mounts)
    model, data = robot.dynamics.model, robot.dynamics.model.createData()
    model.gravity.linear = task.gravity()
    rng = np.random.default_rng(0)
    for branch in task.branch_tasks() or [task]:
        xyz, axes, constrained = branch.targets()
        kinds = [c.tool_kind for c in robot.chains]
        tip = robot.chains[kinds.index(catalog.by_name(branch.tool).kind) if branch.tool != "any" else 0].tip
        ik, fid = AxisIk(robot, tip, margin=0.0), model.getFrameId(tip)
        q = robot.q_home
        for p, a, c in zip(xyz, axes, constrained):
            starts = [q, robot.q_home, *(rng.uniform(model.lowerPositionLimit, model.upperPositionLimit) for _ in range(8))]
            for q0 in starts:
                r = ik.solve(q0, p, a if c else None, iterations=400, position_tol=1e-3, axis_tol=np.radians(1.0))
                if r.ok:
                    break
            assert r.ok, f"{path}: {p} not reached ({r.position_error * 1e3:.1f} mm, {np.degrees(r.axis_error):.1f} deg)"
            q = r.q
            assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            tau = pin.computeGeneralizedGravity(model, data, q) - J[:3].T @ (branch.payload_kg * task.gravity())
            assert np.all(np.abs(tau) <= task.limits.torque_margin * model.effortLimit + 1e-9), (path, p, tau)
    return robot


def test_every_proposal_is_an_assembly_discovery_builds_and_that_meets_the_task(capsys, tmp_path, catalog):
    task_file = tmp_path / "task.yaml"
    task_file.write_text(yaml.safe_dump(SEVERAL))
    code, out, err = run(capsys, "design", task_file, "--out", tmp_path / "out", "--top", 3, "--method", "exhaustive",
                         "--budget", 8000, "--json")
    assert code == 0, err
    report = json.loads(out)
    assert [p["file"] for p in report["proposals"]] == ["design_1.yaml", "design_2.yaml", "design_3.yaml"]
    assert report["method"] == "exhaustive" and report["exhaustive"] and report["pruned_fraction"] > 0.5
    small = parse_task(SEVERAL)
    for p in report["proposals"]:
        assert p["feasible"] and p["max_position_error_mm"] < 1.0 and set(p["worst_torque_ratio"]) and p["modules"] == 5
        code, out, err = run(capsys, "discover", "--bus", f"virtual:{tmp_path / 'out' / p['file']}",
                             "--out", tmp_path / "model", "--collision-samples", "0", "--json")
        assert code == 0 and json.loads(out)["dof"] == p["dof"], err
        check_independently(tmp_path / "out" / p["file"], small, catalog)
    assert (tmp_path / "out" / "report.txt").read_text().startswith(" #")
    code, out, err = run(capsys, "design", task_file, "--out", tmp_path / "out", "--top", 1)
    assert code == 0 and "design_1.yaml" in out.splitlines()[2] or "design_1" in out
    assert sorted(p.name for p in (tmp_path / "out").glob("design_*.yaml")) == ["design_1.yaml"]


def test_a_task_out_of_every_reach_gets_no_proposal_and_says_why(capsys, tmp_path):
    task_file = tmp_path / "far.yaml"
    task_file.write_text(yaml.safe_dump({**SMALL, "points": [{"xyz": [5.0, 0.0, 0.2]}]}))
    code, out, err = run(capsys, "design", task_file, "--out", tmp_path / "out", "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["proposals"] == [] and report["evaluated"] == 0 and report["exhaustive"]
    assert "beyond the chain's length" in report["rejected"][0]["reason"]


def test_one_and_two_local_workers_give_the_same_result(small, catalog):
    one = search(small, catalog, top=5, method="beam")
    pool = workers(small, catalog, 2)
    try:
        two = search(small, catalog, top=5, method="beam", pool=pool)
    finally:
        pool.close()
    assert [e.candidate.key for e in one.best] == [e.candidate.key for e in two.best]
    assert [e.summary() for e in one.best] == [e.summary() for e in two.best]
    assert (one.evaluated, one.evaluations_to_best) == (two.evaluated, two.evaluations_to_best)


TREE = {
    "base_module": "base_single", "modules": ["joint_elbow_m", "joint_straight_m", "link_straight", "pen_tool", "gripper"],
    "branches": [
        {"tool": "pen_tool", "points": [{"xyz": [0.2, 0.5, 0.3]}, {"xyz": [0.3, 0.45, 0.2]}, {"xyz": [0.1, 0.55, 0.35]}]},
        {"tool": "gripper", "payload_kg": 0.5, "points": [{"xyz": [0.2, -0.5, 0.3]}, {"xyz": [0.3, -0.45, 0.2]}]},
    ],
    "limits": {"max_modules": 9},
}


def test_a_task_with_branches_gets_a_tree_with_a_chain_per_branch(capsys, tmp_path, catalog):
    task_file = tmp_path / "tree.yaml"
    task_file.write_text(yaml.safe_dump(TREE))
    code, out, err = run(capsys, "design", task_file, "--out", tmp_path / "out", "--top", 2, "--json")
    assert code == 0, err
    report = json.loads(out)
    assert len(report["proposals"]) == 2 and report["method"].startswith("tree of")
    task = parse_task(TREE)
    for p in report["proposals"]:
        assert p["feasible"] and p["modules"] <= 9
        robot = check_independently(tmp_path / "out" / p["file"], task, catalog)
        assert sorted(c.tool_kind for c in robot.chains) == ["gripper", "pen"]
        assert robot.dof == p["dof"] == len(p["worst_torque_ratio"])
    first = yaml.safe_load((tmp_path / "out" / "design_1.yaml").read_text())["modules"]
    assert sorted({m["connector"] for m in first if m.get("parent") == "base"}) == ["branch_2", "branch_3"]


@pytest.mark.slow
def test_ray_on_a_local_instance_gives_the_same_result(small, catalog):
    pytest.importorskip("ray")
    one = search(small, catalog, top=5, method="beam")
    pool = workers(small, catalog, ray="auto")
    try:
        on_ray = search(small, catalog, top=5, method="beam", pool=pool)
    finally:
        pool.close()
        import ray

        ray.shutdown()
    assert [e.summary() for e in one.best] == [e.summary() for e in on_ray.best]


def test_without_ray_the_option_says_how_to_install_it(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails
    task_file = tmp_path / "task.yaml"
    task_file.write_text(yaml.safe_dump(SMALL))
    code, _, err = run(capsys, "design", task_file, "--ray", "auto", "--out", tmp_path / "out")
    assert code == 2 and "pip install 'plugwork[cluster]'" in err


@pytest.mark.slow
@pytest.mark.parametrize("sheet, largest", [("sheet1", 8), ("sheet2", 9)])
def test_the_papers_sheets_get_an_assembly_no_larger_than_the_papers_arm(catalog, tmp_path, sheet, largest):
    """Sheet 1: no larger than the 4-DOF arm (8 modules); sheet 2: than the 5-DOF arm (9)."""
    from plugwork.design import write_report

    task = load_task(task_path(sheet))
    pool = workers(task, catalog, 2)  # the same result as one process gives, sooner
    try:
        result = search(task, catalog, top=1, pool=pool)
    finally:
        pool.close()
    assert result.best, [e.reason for e in result.rejected]
    assert result.best[0].candidate.size <= largest
    write_report(result, task, catalog, tmp_path)
    check_independently(tmp_path / "design_1.yaml", task, catalog)


def test_the_shipped_tasks_load(catalog):
    for name in ("sheet1", "sheet2"):
        task = load_task(task_path(name))
        assert task.tool == "pen_tool" and len(task.targets()[0]) == 20
    with pytest.raises(TaskError):
        load_task(task_path("no_such_task"))


def test_modules_whose_connectors_do_not_mate_are_never_chained(tmp_path):
    from plugwork.catalog import load_catalog
    from plugwork.catalog.library import DEFAULT_DIR

    text = (DEFAULT_DIR / "link_straight.yaml").read_text()
    text = text.replace("name: link_straight", "name: link_small").replace("id: 1, size: medium", "id: 9, size: medium")
    text = text.replace("{name: input, gender: female, type: emi, size: medium}", "{name: input, gender: female, type: emi, size: small}")
    (tmp_path / "link_small.yaml").write_text(text)
    catalog = load_catalog([tmp_path])
    task = parse_task({**SMALL, "modules": [*SMALL["modules"], "link_small"]})
    result = search(task, catalog, top=3)
    assert result.best and all("link_small" not in e.candidate.key for e in result.best)
    c = result.best[0].candidate
    bad = Candidate(c.base, c.connector, (c.parts[0], Part("link_small")), c.tool)
    assert "does not mate" in Evaluator(task, catalog).limits(bad)


def test_the_readmes_task_files_are_valid_tasks(catalog):
    from pathlib import Path

    text = Path(__file__).parents[1].joinpath("README.md").read_text()
    section = text[text.index("## From task to robot"):text.index("## The web app and the network API")]
    blocks = [b.split("```", 1)[0] for b in section.split("```yaml\n")[1:]]
    assert len(blocks) == 2
    for block in blocks:
        task = parse_task(yaml.safe_load(block), "README")
        for t in task.branch_tasks() or [task]:
            Evaluator(t, catalog)  # every module it names is in the catalog


# proposals that are distinct robots, with a way from home to the task ---------------------
def _same_up_to_zeros(a, b, angles_deg, rng) -> bool:
    """Whether b's tip is a's at every q after a shift of b's joints by mount angles (a
    grid search over the shifts, checked at random q): an independent look at two robots."""
    if a.dof != b.dof:
        return False
    fa, fb = a.dynamics.frame_id(a.chains[0].tip), b.dynamics.frame_id(b.chains[0].tip)
    qs = [rng.uniform(-1, 1, a.dof) for _ in range(3)]
    import itertools

    for delta in itertools.product(np.radians(angles_deg), repeat=a.dof):
        if all(np.allclose(a.dynamics.frame_pose(fa, q), b.dynamics.frame_pose(fb, q + np.array(delta)), atol=1e-9)
               for q in qs):
            return True
    return False


def test_no_two_proposals_are_the_same_robot_up_to_a_joints_zero(small, catalog):
    """A straight joint turned about its axis, or a module turned about the axis of such a
    joint upstream, is the same robot with a joint's zero shifted: one proposal."""
    ev = Evaluator(small, catalog)
    rng = np.random.default_rng(1)
    angles = sorted({a % 360 for a in small.mount_angles_deg})
    same = Candidate("base_single", "branch_1", (Part("joint_straight_m", 90.0), Part("link_straight"),
                                                 Part("joint_elbow_m")), Part("pen_tool"))
    turned = Candidate("base_single", "branch_1", (Part("joint_straight_m"), Part("link_straight"),
                                                   Part("joint_elbow_m", 270.0)), Part("pen_tool"))
    other = Candidate("base_single", "branch_1", (Part("joint_elbow_m", 90.0), Part("link_straight"),
                                                  Part("joint_straight_m")), Part("pen_tool"))
    assert ev.space.robot(same) == ev.space.robot(turned)
    assert _same_up_to_zeros(ev.robot(same), ev.robot(turned), angles, rng)  # the check sees what the key says
    flipped = Candidate("base_single", "branch_1", (Part("joint_elbow_m"), Part("link_straight"),
                                                    Part("joint_straight_m")), Part("pen_tool"))
    assert ev.space.robot(other) != ev.space.robot(flipped)  # an elbow on the base: its Ω turns no joint
    assert not _same_up_to_zeros(ev.robot(other), ev.robot(flipped), angles, rng)
    several = parse_task(SEVERAL)
    result = search(several, catalog, top=5)
    robots = [Evaluator(several, catalog).robot(e.candidate) for e in result.best]
    assert len(robots) == 5
    for i in range(len(robots)):
        for j in range(i + 1, len(robots)):
            assert not _same_up_to_zeros(robots[i], robots[j], angles, rng), (result.best[i].candidate.key,
                                                                                result.best[j].candidate.key)


def test_the_way_home_is_the_straight_line_else_through_a_waypoint_else_refused():
    """design.path on a joint space whose forbidden part is known: a box between home and
    goal is gone round; a wall across the whole space is refused, saying where it touched."""
    from plugwork.design.path import STEP, home_path, line

    class Forbidden:
        def __init__(self, lo, hi):
            self.lo, self.hi = np.array(lo), np.array(hi)

        def touching(self, q):
            return "link touches link" if np.all(q >= self.lo) and np.all(q <= self.hi) else ""

        def first(self, qs):
            for n, q in enumerate(qs):
                if self.touching(q):
                    return n, self.touching(q)
            return -1, ""

    home, goal, lower, upper = np.array([-1.0, 0.0]), np.array([1.0, 0.0]), np.full(2, -2.0), np.full(2, 2.0)
    box = Forbidden([-0.2, -0.2], [0.2, 0.2])
    way, why = home_path(box, home, goal, lower, upper)
    assert why == "" and len(way) == 3 and np.allclose(way[0], home) and np.allclose(way[-1], goal)
    samples = np.vstack([line(a, b) for a, b in zip(way, way[1:])])
    assert not any(box.touching(q) for q in samples)  # round the box, not through it
    assert np.abs(np.diff(line(way[0], way[1]), axis=0)).max() <= STEP + 1e-12
    way, _ = home_path(Forbidden([5, 5], [6, 6]), home, goal, lower, upper)
    assert len(way) == 2  # nothing in the way: the straight line
    way, why = home_path(Forbidden([-0.2, -2.0], [0.2, 2.0]), home, goal, lower, upper)
    assert way is None and why.startswith("link touches link 4") and "no way through 16 waypoints" in why
    way, why = home_path(Forbidden([-1.5, -0.5], [-0.5, 0.5]), home, goal, lower, upper)
    assert way is None and why == "link touches link at the home pose"


def test_a_proposal_whose_way_home_is_blocked_is_not_proposed(small, catalog, monkeypatch):
    """An obstacle across the straight way from the home pose to the first point, clear of
    every point's solution: without a waypoint round it the candidate is refused, naming
    the touch; the proposals of the task without it all have their way."""
    from plugwork.design import path as P
    from plugwork.design.task import Obstacle

    ev = Evaluator(small, catalog)
    best = search(small, catalog, top=1).best[0]
    assert best.stage == "ok"
    robot = ev.robot(best.candidate)
    dyn = robot.dynamics
    first = 0  # the task's first point
    tool = robot.bodies.bodies[-1]  # the pen, whose collision cylinder is about its body's Z
    shape = dyn.frame_pose(dyn.frame_id(tool.name), (robot.q_home + best.solutions[first]) / 2) @ np.append(
        tool.collision[0].origin.xyz, 1.0)
    blocked = small.model_copy(update={"obstacles": (Obstacle(box=(0.03, 0.03, 0.03), xyz=tuple(shape[:3])),)})
    monkeypatch.setattr(P, "WAYPOINTS", 0)
    e = Evaluator(blocked, catalog).evaluate(best.candidate)
    assert e.stage == "path" and not e.feasible, (e.stage, e.reason)
    assert e.reason.startswith(f"no way from the home pose to point {first}: ") and "touches obstacle_0" in e.reason
    monkeypatch.undo()  # with its waypoints, the way goes round the box
    round_it = Evaluator(blocked, catalog).evaluate(best.candidate)
    assert round_it.stage == "ok" and len(round_it.way_home) == 3
    assert len(best.way_home) == 2 and np.allclose(best.way_home[-1], best.solutions[0])  # no box: straight
