"""The torque controller on the MuJoCo plant: stiffness, damping, hierarchy, limits, reshape, fallback."""

import math

import numpy as np
import pinocchio as pin
import pytest
import yaml

from mj import MjProbe
from plugwork.control import PAPER_STACK, CartesianImpedance, ControlError, Controller, LimitScale, StackSpec, load_stack
from plugwork.control.trajectory import Circle, MinJerk
from plugwork.model.mjcf import write_mjcf
from plugwork.sim import ModelErrorSpec, Plant, PlantConfig, perturb
from plugwork.sim.closed_loop import run

IDEAL = PlantConfig(profile="ideal", friction=False)  # the control law's own properties, in the model's world
K_LIN = 2500.0
ROBOTS = ["arm4_pen", "arm5_pen", "arm7_gripper", "two_arms"]


def loop(robot, duration, trajectories=None, config=IDEAL, spec=PAPER_STACK, q0=None, setup=None):
    controller = Controller(robot, spec)
    plant = Plant(robot, config)
    q0 = robot.q_home if q0 is None else q0
    plant.reset(q0)
    controller.reshape(robot, q0)
    if setup:
        setup(controller, plant)
    return controller, plant, run(controller, plant, duration, trajectories)


# --- the plant ---------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ROBOTS + ["hub_tree"])
def test_mjcf_matches_the_urdf_import(robots, name):
    import mujoco

    robot = robots[name]
    m = mujoco.MjModel.from_xml_string(write_mjcf(robot.bodies))
    d = mujoco.MjData(m)
    names = [j.name for j in robot.joints]
    idx = np.array([m.jnt_dofadr[m.joint(n).id] for n in names])
    probe = MjProbe(robot.urdf, names)  # URDF import: no armature
    # names, actuators and joint parameters come from the catalog
    assert {m.site(i).name for i in range(m.nsite)} == {f.name for f in robot.bodies.frames}
    assert {m.body(i).name for i in range(1, m.nbody)} == {b.name for b in robot.bodies.bodies}
    for j in robot.joints:
        a = m.actuator(j.name)
        np.testing.assert_allclose(m.actuator_ctrlrange[a.id], [-j.effort, j.effort])
        dof = m.jnt_dofadr[m.joint(j.name).id]
        assert (m.dof_armature[dof], m.dof_damping[dof], m.dof_frictionloss[dof]) == pytest.approx(
            (j.armature, j.viscous, j.coulomb))
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform([j.lower for j in robot.joints], [j.upper for j in robot.joints])
        v = rng.uniform(-1, 1, robot.dof)
        d.qpos[idx], d.qvel[idx] = q, v
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        probe.set(q, v)
        M_mjcf = M[np.ix_(idx, idx)] - np.diag([j.armature for j in robot.joints])
        np.testing.assert_allclose(M_mjcf, probe.mass_matrix(), atol=1e-9)
        np.testing.assert_allclose(d.qfrc_bias[idx], probe.bias(), atol=1e-9)


def test_model_error_is_seeded_and_bounded(robots):
    tree = robots["arm5_pen"].bodies
    spec = ModelErrorSpec(mass=0.1, com=0.005, inertia=0.1, seed=3)
    a, b = perturb(tree, spec), perturb(tree, spec)
    assert [x.mass for x in a.bodies] == [x.mass for x in b.bodies]
    ratios = np.array([x.mass / y.mass for x, y in zip(a.bodies, tree.bodies)])
    assert np.all(np.abs(ratios - 1) <= 0.1) and np.any(np.abs(ratios - 1) > 0.01)
    shift = np.array([x.com - y.com for x, y in zip(a.bodies, tree.bodies)])
    assert np.abs(shift).max() <= 0.005
    assert perturb(tree, ModelErrorSpec(mass=0.1, seed=4)).bodies[1].mass != a.bodies[1].mass


# --- closed loop ---------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ROBOTS)
def test_steady_state_error_is_force_over_stiffness(robots, name):
    robot = robots[name]
    force = np.array([10.0, 0, 0])

    def push(controller, plant):
        plant.push(controller.frames[0], force)

    controller, plant, log = loop(robot, 2.5, setup=push)
    f = controller.frames[0]
    ref = controller.reference(f).pose[:3, 3]
    e = log.actual[f][-300:].mean(axis=0) - ref
    assert e[0] == pytest.approx(force[0] / K_LIN, rel=0.05)
    assert abs(e[1]) < 1e-4 and abs(e[2]) < 5e-4
    assert log.fallback.sum() == 0


def _modal_damping(robot, log, frame, controller):
    """Fit z̈ + c1 ż + c0 z = 0 to the most excited modal coordinate of the position error."""
    q = log.q[-1]
    dyn = robot.dynamics
    M = dyn.crba(q)
    J = dyn.frame_jacobian(dyn.frame_id(frame), q)[:3]
    Lam = np.linalg.inv(J @ np.linalg.solve(M, J.T))
    # translational modes of Λ ë + D ė + K e: with K = k I, V from eigh(K, Λ) = eigenvectors of Λ
    _, V = np.linalg.eigh(Lam)
    e = log.actual[frame] - log.reference[frame]
    z = e @ V
    i = np.argmax(np.abs(z).max(axis=0))
    dt = log.time[1] - log.time[0]
    zi = z[:, i]
    zd = np.gradient(zi, dt)
    zdd = np.gradient(zd, dt)
    A = np.column_stack([zd, zi])[5:-5]
    c1, c0 = np.linalg.lstsq(A, -zdd[5:-5], rcond=None)[0]
    return c1 / (2 * math.sqrt(c0))


@pytest.mark.parametrize("name", ["arm5_pen", "arm7_gripper"])
def test_closed_loop_damping_ratio_is_0_7(robots, name):
    robot = robots[name]
    spec = StackSpec(levels=((CartesianImpedance(task="cartesian_impedance", stiffness=(K_LIN,) * 3 + (0, 0, 0)),),))

    def step(controller, plant):
        f = controller.frames[0]
        pose = controller.reference(f).pose.copy()
        pose[:3, 3] += [0.002, -0.001, 0.0015]
        controller.set_reference(f, pose)

    controller, plant, log = loop(robot, 0.6, spec=spec, setup=step)
    assert _modal_damping(robot, log, controller.frames[0], controller) == pytest.approx(0.7, abs=0.05)


@pytest.mark.parametrize("name", ROBOTS)
def test_circle_and_step_converge(robots, name):
    robot = robots[name]
    controller = Controller(robot)
    f = controller.frames[0]
    start = controller.reference(f).pose[:3, 3].copy()
    # a circle in the arm's vertical plane below the start (away from the stretched-out
    # singularity), then a step
    circle = Circle(start, 0.04, 2.0, u=(0, 0, 1), w=(1, 0, 0))
    _, plant, log = loop(robot, 3.0, {f: circle})
    err = log.error(f)
    assert err[1500:].max() < 5e-4, err[1500:].max()
    _, plant, log = loop(robot, 1.5, {f: MinJerk(start, start + [0.03, 0, -0.03], 0.5)})
    assert log.error(f)[-200:].max() < 2e-4


def test_hierarchy_keeps_level_one_exact(robots):
    level1 = StackSpec(levels=PAPER_STACK.levels[:1])
    rng = np.random.default_rng(2)
    for name in ("arm7_gripper", "arm4_pen"):
        robot = robots[name]
        dyn = robot.dynamics
        both, top = Controller(robot), Controller(robot, level1)
        fid = dyn.frame_id("ee_A")
        for _ in range(10):
            q = robot.q_home + rng.uniform(-0.3, 0.3, robot.dof)
            v = rng.uniform(-0.3, 0.3, robot.dof)
            goal = both.reference("ee_A").pose.copy()
            goal[:3, 3] += rng.uniform(-0.01, 0.01, 3)
            for c in (both, top):
                c.set_reference("ee_A", goal)
                c.set_posture(robot.q_home + 0.2)
            acc = []
            for c in (both, top):
                tau = c.step(q, v)
                qdd = dyn.aba(q, v, tau)
                pin.forwardKinematics(dyn.model, dyn.data, q, v, qdd)
                a = pin.getFrameClassicalAcceleration(dyn.model, dyn.data, fid, pin.LOCAL_WORLD_ALIGNED).vector
                acc.append(a[:3])
            np.testing.assert_allclose(acc[0], acc[1], atol=1e-4 * (1 + np.abs(acc[1]).max()))
            assert both.status.mode == top.status.mode == "qp"


def test_posture_is_reached_in_the_null_space(robots):
    robot = robots["arm7_gripper"]
    dyn = robot.dynamics
    q0 = robot.q_home
    J = dyn.frame_jacobian(dyn.frame_id("ee_A"), q0)[[0, 1, 2, 3, 4]]
    N = np.eye(7) - np.linalg.pinv(J) @ J
    target = q0 + N @ np.array([0.3, -0.2, 0.4, 0.1, -0.3, 0.2, 0.1])
    spec = StackSpec(levels=(PAPER_STACK.levels[0], (PAPER_STACK.levels[1][0].model_copy(update={"stiffness": 60.0}),)))
    controller, plant, log = loop(robot, 4.0, spec=spec, setup=lambda c, p: c.set_posture(target))
    before = np.linalg.norm(N @ (q0 - target))
    after = np.linalg.norm(N @ (log.q[-1] - target))
    assert after < 0.2 * before
    assert log.error("ee_A").max() < 1e-3  # the tip stayed put meanwhile


def test_yaw_is_left_out_of_the_pen_task(robots):
    robot = robots["arm4_pen"]
    controller = Controller(robot)
    q = robot.q_home
    g = robot.dynamics.gravity(q)
    pose = controller.reference("ee_A").pose.copy()
    turned = pose.copy()
    turned[:3, :3] = pose[:3, :3] @ pin.rpy.rpyToMatrix(0, 0, 0.8)  # about the pen's own axis
    controller.set_reference("ee_A", turned)
    np.testing.assert_allclose(controller.step(q, np.zeros(4)), g, atol=1e-6)
    tilted = pose.copy()
    tilted[:3, :3] = pose[:3, :3] @ pin.rpy.rpyToMatrix(0, 0.2, 0)
    controller.set_reference("ee_A", tilted)
    assert np.abs(controller.step(q, np.zeros(4)) - g).max() > 0.5


@pytest.mark.slow
@pytest.mark.parametrize("name", ["arm7_gripper", "arm4_pen"])
def test_limits_hold_over_a_long_random_run(robots, name):
    robot = robots[name]
    rng = np.random.default_rng(11)
    controller = Controller(robot)
    plant = Plant(robot, PlantConfig())  # the realistic world: limits hold there too
    plant.reset(robot.q_home)
    f = controller.frames[0]
    home = controller.reference(f).pose[:3, 3].copy()
    state = plant.state()
    lower = np.array([j.lower for j in robot.joints])
    upper = np.array([j.upper for j in robot.joints])
    vmax = np.array([j.velocity for j in robot.joints])
    effort = np.array([j.effort for j in robot.joints])
    worst_v = 0.0
    for k in range(10000):
        if k % 400 == 0:  # a far random target every 0.4 s
            pose = controller.reference(f).pose.copy()
            pose[:3, 3] = home + rng.uniform(-0.4, 0.4, 3)
            controller.set_reference(f, pose)
        tau = controller.step(state.q, state.v)
        assert np.all(np.abs(tau) <= effort + 1e-9)
        state = plant.step(tau)
        assert np.all(state.q >= lower) and np.all(state.q <= upper), (k, state.q)
        worst_v = max(worst_v, float(np.max(np.abs(state.v) / vmax)))
    assert worst_v <= 1.0
    assert plant.saturated_steps == 0


def test_one_spec_file_reshapes_from_4_to_5_dof(robots, tmp_path):
    path = tmp_path / "stack.yaml"
    path.write_text(yaml.safe_dump({
        "levels": [
            [{"task": "cartesian_impedance", "frame": "ee_A", "stiffness": [2500, 2500, 2500, 20, 20, 0],
              "damping_ratio": 0.7}],
            [{"task": "posture", "stiffness": 30.0}],
        ]
    }))
    spec = load_stack(path)
    four, five = robots["arm4_pen"], robots["arm5_pen"]
    controller = Controller(four, spec)
    gains = [(t.k.copy(), t.spec) for t in controller.cartesian_tasks]
    plant = Plant(four, IDEAL)
    plant.reset(four.q_home)
    start = controller.reference("ee_A").pose[:3, 3].copy()
    log = run(controller, plant, 1.5, {"ee_A": MinJerk(start, start + [-0.03, 0, -0.03], 0.6)})
    assert log.error("ee_A")[-100:].max() < 2e-4
    # the person plugs in a joint: new model, new plant, measured state
    plant5 = Plant(five, IDEAL)
    q5 = five.q_home + 0.1
    state = plant5.reset(q5)
    controller.reshape(five, state.q)
    assert controller.spec is spec and controller.model.nv == 5
    assert [(t.k.tolist(), t.spec) for t in controller.cartesian_tasks] == [(k.tolist(), s) for k, s in gains]
    # first torque after the reshape: the new model's gravity compensation, nothing else
    np.testing.assert_allclose(controller.step(state.q, state.v), five.dynamics.gravity(state.q), atol=1e-6)
    start = controller.reference("ee_A").pose[:3, 3].copy()
    log = run(controller, plant5, 1.5, {"ee_A": MinJerk(start, start + [-0.03, 0, 0.02], 0.6)})
    assert log.error("ee_A")[-100:].max() < 2e-4
    assert log.fallback.sum() == 0


def test_infeasible_limits_fall_back_to_gravity_compensation(robots):
    robot = robots["arm7_gripper"]
    spec = PAPER_STACK.model_copy(update={"limits": LimitScale(torque=0.01, acceleration=0.01)})
    controller = Controller(robot, spec)
    q, v = robot.q_home, np.full(7, 0.2)
    tau = controller.step(q, v)
    assert controller.status.mode == "fallback" and "infeasible" in controller.status.reason
    assert controller.status.fallbacks == 1
    expected = robot.dynamics.gravity(q) - spec.fallback_damping * np.diag(robot.dynamics.crba(q)) * v
    np.testing.assert_allclose(tau, np.clip(expected, -controller.limits.effort, controller.limits.effort))


def test_solver_failure_and_bad_state_never_escape(robots, monkeypatch):
    import ctypes

    import plugwork.control.core as core

    robot = robots["arm5_pen"]
    controller = Controller(robot)

    @ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)
    def failing_daqp(result, problem, settings):  # DAQP's entry, as if it gave up: exit flag -3
        ctypes.c_int.from_address(result + 4 * core.EXITFLAG_INT).value = -3

    with monkeypatch.context() as m:
        m.setattr(core, "QUADPROG", ctypes.cast(failing_daqp, ctypes.c_void_p).value)
        tau = controller.step(robot.q_home, np.zeros(5))
    assert controller.status.mode == "fallback" and controller.status.reason == "level 1: QP failed (DAQP exit flag -3)"
    np.testing.assert_allclose(tau, robot.dynamics.gravity(robot.q_home))
    tau = controller.step(np.full(5, np.nan), np.zeros(5))
    assert controller.status.mode == "fallback" and np.all(np.isfinite(tau))
    controller.step(robot.q_home, np.zeros(5))
    assert controller.status.mode == "qp"


def test_stack_errors_are_clear(robots, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("levels:\n  - - {task: cartesian_impedance, stiffness: [1, 2, 3]}\n")
    with pytest.raises(ControlError, match=r"bad.yaml: levels.0.0.cartesian_impedance.stiffness"):
        load_stack(bad)
    spec = StackSpec(levels=((CartesianImpedance(task="cartesian_impedance", frame="ee_B"),),))
    with pytest.raises(ControlError, match=r"no frame 'ee_B' on this robot; chain tips are \['ee_A'\]"):
        Controller(robots["arm4_pen"], spec)


def test_ee_star_binds_every_chain(robots):
    controller = Controller(robots["two_arms"])
    assert controller.frames == ["ee_A", "ee_B"]
    controller.reshape(robots["arm4_pen"])
    assert controller.frames == ["ee_A"]


def test_torques_equal_the_recording_made_before_identification_existed(robots):
    """With no identified unit (and so no friction feedforward) the controller is the one of
    before: its torques on recorded states (tests/data/controller_torques.npz, made with the
    implementation preceding identification) are equal to rounding (1e-8 N m)."""
    from conftest import DATA

    rec = np.load(DATA / "controller_torques.npz")
    same_bodies = {"arm4_cia402": "arm4_pen"}  # its joints are variants of arm4_pen's, with CiA 402 drives
    for name, robot in robots.items():
        c = Controller(robot, PAPER_STACK)
        recorded = same_bodies.get(name, name)
        for q, v, off, tau, g in zip(*(rec[f"{recorded}__{k}"] for k in ("q", "v", "offset", "tau", "gravity"))):
            c.hold(robot.q_home)
            for f in c.frames:
                c.track(f, c.reference(f).pose[:3, 3] + off, np.zeros(3), np.zeros(3))
            np.testing.assert_allclose(c.step(q, v), tau, rtol=0, atol=1e-8, err_msg=name)
            np.testing.assert_allclose(c.gravity_compensation(q, v, 2.0), g, rtol=0, atol=1e-9, err_msg=name)


def _stacks():
    from plugwork.control import Posture

    cart = PAPER_STACK.levels[0][0]
    posture = PAPER_STACK.levels[1][0]
    return {
        "paper": PAPER_STACK,
        "cartesian only": StackSpec(levels=PAPER_STACK.levels[:1]),
        "two tasks on one level": StackSpec(levels=((cart, posture.model_copy(update={"stiffness": 5.0})),)),
        "fixed desired mass, full pose": StackSpec(levels=(
            (cart.model_copy(update={"desired_mass": (3.0,) * 3 + (0.1,) * 3, "stiffness": (800.0,) * 3 + (10.0,) * 3}),),
            (posture,))),
        "three levels, torque limits only": StackSpec(
            levels=((cart.model_copy(update={"stiffness": (1000.0, 1000.0, 1000.0, 0, 0, 0)}),),
                    (cart.model_copy(update={"stiffness": (0, 0, 0, 30.0, 30.0, 0)}),), (Posture(task="posture"),)),
            constraints=("joint_torque",)),
    }


@pytest.mark.parametrize("stack", list(_stacks()))
def test_the_compiled_step_computes_what_the_python_one_says(robots, stack):
    """control.core's one compiled call against Controller.problem + qp.solve_levels (the
    readable statement of the same step), on random states of every example: equal to 1e-9."""
    spec = _stacks()[stack]
    rng = np.random.default_rng(3)
    compared = 0
    for name, robot in robots.items():
        c = Controller(robot, spec)
        lower, upper = np.array([j.lower for j in robot.joints]), np.array([j.upper for j in robot.joints])
        for _ in range(15):
            q = rng.uniform(0.7 * lower, 0.7 * upper)
            v = rng.uniform(-0.5, 0.5, robot.dof)
            for f in c.frames:
                c.track(f, c.reference(f).pose[:3, 3] + rng.uniform(-0.02, 0.02, 3), rng.uniform(-0.1, 0.1, 3),
                        rng.uniform(-1, 1, 3))
            compiled, why = c._solve(q, v)
            python, why_python = c.solve_in_python(q, v)
            assert (compiled is None) == (python is None) and why == why_python, (name, why, why_python)
            if python is not None:
                np.testing.assert_allclose(compiled, python, rtol=0, atol=1e-9, err_msg=name)
                compared += 1
    assert compared >= 60


def test_daqp_is_reached_through_its_c_entry_with_its_own_struct_layout(monkeypatch):
    """control.core fills DAQP 0.11's structs by hand; before the first step it checks that
    the C entry gives what DAQP's Python entry gives, and refuses a DAQP that does not."""
    import ctypes

    import plugwork.control.core as core

    core.check_daqp()  # the installed DAQP: the same answer through both entries

    @ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)
    def other_layout(result, problem, settings):  # "solves", but reads x's address from the wrong word
        ctypes.c_int.from_address(result + 4 * core.EXITFLAG_INT).value = 1

    monkeypatch.setattr(core, "QUADPROG", ctypes.cast(other_layout, ctypes.c_void_p).value)
    with pytest.raises(ControlError, match=r"install daqp 0.11"):
        core.check_daqp()
