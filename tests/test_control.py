"""The torque controller on the MuJoCo plant: stiffness, damping, hierarchy, limits, reshape, fallback."""

import math

import numpy as np
import pinocchio as pin
import pytest
import yaml

from mj import MjProbe
from plugwork.control import (PAPER_STACK, CartesianImpedance, ControlError, Controller, LimitDampers, LimitScale, Posture,
                              StackSpec, load_stack)
from plugwork.control.trajectory import Circle, MinJerk
from plugwork.model.mjcf import finger_joints, write_mjcf
from plugwork.sim import ModelErrorSpec, Plant, PlantConfig, perturb
from plugwork.sim.closed_loop import run

IDEAL = PlantConfig(profile="ideal", friction=False)  # the control law's own properties, in the model's world
K_LIN = 2500.0
# the paper's stack without the integral term: the impedance's own law
LAW = StackSpec(levels=((CartesianImpedance(task="cartesian_impedance", integral_time=0.0),), (Posture(task="posture"),)))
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
    fingers = {n for c in robot.chains if c.actuation for n in finger_joints(c.tool)}  # the gripper's own, open
    assert {m.body(i).name for i in range(1, m.nbody)} == {b.name for b in robot.bodies.bodies} | fingers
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

    controller, plant, log = loop(robot, 2.5, setup=push, spec=LAW)
    f = controller.frames[0]
    ref = controller.reference(f).pose[:3, 3]
    e = log.actual[f][-300:].mean(axis=0) - ref
    assert e[0] == pytest.approx(force[0] / K_LIN, rel=0.05)
    assert abs(e[1]) < 1e-4 and abs(e[2]) < 5e-4
    assert log.fallback.sum() == 0


@pytest.mark.parametrize("name", ["arm4_pen", "arm7_gripper"])
def test_the_integral_term_takes_a_steady_force_out_and_gives_way_to_a_push(robots, name):
    """10 N against 2500 N/m is 4 mm without the integral term; with it (0.15 s) the pose is
    reached. 40 N (16 mm, beyond ten bands of 1 mm) is a push: the integral gives way, and
    the arm is as compliant as without it."""
    robot = robots[name]
    for newtons, left in ((10.0, 0.0), (40.0, 40.0 / K_LIN)):
        def push(controller, plant):
            controller.integrate(True)
            plant.push(controller.frames[0], np.array([newtons, 0, 0]))

        controller, plant, log = loop(robot, 3.0, setup=push)
        f = controller.frames[0]
        e = log.actual[f][-300:].mean(axis=0) - controller.reference(f).pose[:3, 3]
        assert abs(e[0] - left) < 0.05 * newtons / K_LIN, (newtons, e)
        assert np.abs(e[1:]).max() < 5e-4 and log.fallback.sum() == 0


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
    spec = StackSpec(levels=((CartesianImpedance(task="cartesian_impedance", stiffness=(K_LIN,) * 3 + (0, 0, 0),
                                                 integral_time=0.0),),))

    def step(controller, plant):
        f = controller.frames[0]
        pose = controller.reference(f).pose.copy()
        pose[:3, 3] += [0.002, -0.001, 0.0015]
        controller.set_reference(f, pose)

    controller, plant, log = loop(robot, 0.6, spec=spec, setup=step)
    assert _modal_damping(robot, log, controller.frames[0], controller) == pytest.approx(0.7, abs=0.05)
    # with the integral term (0.15 s) a step overshoots by what its band lets it wind up (1 mm/0.15 s
    # over the transient), whatever the step's size, and is then reached
    def step_integrating(controller, plant):
        controller.integrate(True)
        step(controller, plant)

    _, _, with_integral = loop(robot, 0.6, setup=step_integrating, spec=StackSpec(levels=((CartesianImpedance(
        task="cartesian_impedance", stiffness=(K_LIN,) * 3 + (0, 0, 0), integral_time=0.15),),)))
    f = controller.frames[0]
    start, goal = with_integral.actual[f][0], with_integral.reference[f][-1]
    progress = (with_integral.actual[f] - start) @ (goal - start) / np.dot(goal - start, goal - start)
    overshoot = (progress.max() - 1) * np.linalg.norm(goal - start)
    assert overshoot < 1.5e-3 and abs(progress[-50:].mean() - 1) < 0.05, (overshoot, progress[-50:].mean())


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
    worst_v, closest = 0.0, np.inf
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
        if controller.avoidance.nearest is not None:
            closest = min(closest, controller.avoidance.nearest.distance)
    assert worst_v <= 1.0
    assert plant.saturated_steps == 0
    # the targets fold the arm onto itself at full speed: its links still keep apart (measured
    # 12.5-80 mm; safety 10 mm)
    assert closest >= 0.8 * PAPER_STACK.self_collision.safety


def _posture_beyond_the_wrist_limit(robot, dampers: LimitDampers, periods: int = 5000) -> tuple:
    """A posture-only stack sent 1 rad past the wrist's upper limit from home, on the ideal
    plant: (the limits the stack keeps, the wrist's q and q̇ each period)."""
    controller = Controller(robot, StackSpec(levels=((Posture(task="posture"),),), limit_dampers=dampers))
    plant = Plant(robot, IDEAL)
    plant.reset(robot.q_home)
    i = robot.dof - 1
    target = robot.q_home.copy()
    target[i] = robot.joints[i].upper + 1.0
    controller.set_posture(target)
    state, q, v = plant.state(), [], []
    for _ in range(periods):
        state = plant.step(controller.step(state.q, state.v))
        q.append(state.q[i])
        v.append(state.v[i])
    assert controller.status.fallbacks == 0
    return controller.limits, i, np.array(q), np.array(v)


def test_a_joint_slows_into_its_limit_and_speeds_up_to_its_velocity_limit_gently(robots):
    """The limit dampers: inside `influence` of the position limit the wrist approaches at
    most at gain · room / influence (after the braking its entry speed needs), and settles
    there; the last 5 % to the velocity limit take several `velocity_time`s. Without the
    dampers the same wrist is still going 5 times as fast 20 mrad from its limit, and takes
    those 5 % at full acceleration, in a third of the time or less."""
    robot = robots["arm4_pen"]
    dampers = LimitDampers()
    limits, i, q, v = _posture_beyond_the_wrist_limit(robot, dampers)
    _, _, q0, v0 = _posture_beyond_the_wrist_limit(robot, LimitDampers(influence=1e-9, velocity_time=1e-9))
    upper, vmax = limits.upper[i], limits.velocity[i]
    hard = robot.joints[i].upper
    assert q.max() <= hard and q0.max() <= hard  # the catalog's limit in both
    room = upper - q
    allowed = dampers.gain * np.maximum(room, 0) / dampers.influence + 0.02
    entered = np.argmax(room < dampers.influence)
    braked = entered + np.argmax(v[entered:] <= allowed[entered:])  # once the entry speed is braked off
    inside = (np.arange(len(q)) >= braked) & (room < dampers.influence)
    assert inside.sum() > 200
    assert np.all(v[inside] <= allowed[inside])
    assert abs(room[-1]) < 0.002  # it arrives
    close, close0 = room < 0.02, (upper - q0) < 0.02
    assert v0[close0].max() > 5 * v[close].max(), (v0[close0].max(), v[close].max())
    assert np.all(np.abs(v) <= vmax * (1 + 1e-6))
    rise = lambda w: np.argmax(w >= 0.999 * vmax) - np.argmax(w >= 0.95 * vmax)  # noqa: E731  periods, 95 -> 99.9 %
    assert v.max() >= 0.999 * vmax and rise(v) >= 3 * rise(v0), (rise(v), rise(v0))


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
    from plugwork.control import CartesianPosition, PenAxis, Posture

    cart = PAPER_STACK.levels[0][0]
    posture = PAPER_STACK.levels[1][0]
    return {
        "paper": PAPER_STACK,
        "cartesian only": StackSpec(levels=PAPER_STACK.levels[:1]),
        "two tasks on one level": StackSpec(levels=((cart, posture.model_copy(update={"stiffness": 5.0})),)),
        "fixed desired mass, full pose": StackSpec(levels=(
            (cart.model_copy(update={"desired_mass": (3.0,) * 3 + (0.1,) * 3, "stiffness": (800.0,) * 3 + (10.0,) * 3}),),
            (posture,))),
        "weighted tasks of every type on one level": StackSpec(levels=((
            CartesianPosition(task="cartesian_position", weight=(4.0, 1.0, 0.5)),
            PenAxis(task="pen_axis", stiffness=15.0, weight=2.0),
            posture.model_copy(update={"stiffness": 5.0, "weight": {"*": 0.5, "*_m2_joint": 3.0}})),)),
        "fixed desired mass, weighted axes": StackSpec(levels=(
            (cart.model_copy(update={"desired_mass": (3.0,) * 3 + (0.1,) * 3, "stiffness": (800.0,) * 3 + (10.0,) * 3,
                                     "weight": (1.0, 2.0, 3.0, 0.5, 0.5, 1.0)}),),
            (posture.model_copy(update={"weight": 4.0}),))),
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


# --- soft priorities: weights between the tasks of one level -----------------------------------

def _free_stack(*tasks):
    """One level, no limits that bind: the level's solution is its weighted least squares."""
    return StackSpec(levels=(tuple(tasks),), constraints=())


def _weighted_optimum(blocks, n):
    """argmin Σ ‖W_i^½ (A_i x − b_i)‖² + ε‖x‖², ε as the step regularises (a direct solve)."""
    from plugwork.control.qp import REGULARISATION

    H = sum(A.T @ (w[:, None] * A) for A, b, w in blocks)
    g = sum(A.T @ (w * b) for A, b, w in blocks)
    return np.linalg.solve(H + REGULARISATION * (np.trace(H) / n + 1.0) * np.eye(n), g)


def _state(robot, rng):
    return robot.q_home + rng.uniform(-0.3, 0.3, robot.dof), rng.uniform(-0.1, 0.1, robot.dof)


SOFT = (300.0,) * 3  # N/m: the torques these tests ask stay well inside the limits


def test_two_weighted_tasks_on_one_level_give_the_weighted_least_squares_optimum(robots):
    """Position task and posture on one level: δτ is the direct solve of the weighted sum, and
    the heavier a task's weight, the less of it is left (the paper's ‖Ax − b‖²_W)."""
    from plugwork.control import CartesianPosition, Posture

    robot = robots["arm7_gripper"]
    rng = np.random.default_rng(5)
    q, v = _state(robot, rng)
    unweighted = Controller(robot, _free_stack(CartesianPosition(task="cartesian_position", stiffness=SOFT),
                                         Posture(task="posture")))
    unweighted.set_posture(robot.q_home + 0.2)
    goal = unweighted.reference("ee_A").pose.copy()
    goal[:3, 3] += (0.02, -0.01, 0.015)
    unweighted.set_reference("ee_A", goal)
    p = unweighted.problem(q, v)
    A, b = p.rows[0]
    A1, b1, A2, b2 = A[:3], b[:3], A[3:], b[3:]
    left = []
    for w in (0.1, 1.0, 10.0, 100.0):
        c = Controller(robot, _free_stack(CartesianPosition(task="cartesian_position", stiffness=SOFT, weight=w),
                                          Posture(task="posture")))
        c.set_posture(robot.q_home + 0.2)
        c.set_reference("ee_A", goal)
        x = c.step(q, v) - p.nle
        assert c.status.mode == "qp"
        direct = _weighted_optimum([(A1, b1, np.full(3, w)), (A2, b2, np.ones(robot.dof))], robot.dof)
        np.testing.assert_allclose(x, direct, rtol=1e-7, atol=1e-9 * np.abs(direct).max())
        left.append((np.linalg.norm(A1 @ x - b1), np.linalg.norm(A2 @ x - b2)))
    cart, post = np.array(left).T
    assert np.all(np.diff(cart) < 0) and np.all(np.diff(post) > 0), left
    assert cart[-1] < 0.05 * cart[0]


def test_per_axis_and_per_joint_weights_act_on_their_axis_and_joint(robots):
    """Per-row weights are stated in the task's own coordinates: the tip's x, y, z
    (J M⁻¹ δτ against its target, however the rows are rotated inside) and each joint's
    mass-normalised torque M^-½ δτ."""
    from plugwork.control import CartesianPosition, Posture

    robot = robots["arm7_gripper"]
    dyn = robot.dynamics
    rng = np.random.default_rng(6)
    q, v = _state(robot, rng)
    axes, joints = np.array([25.0, 1.0, 0.2]), np.array([1.0, 0.1, 1.0, 1.0, 4.0, 1.0, 1.0])
    pattern = {robot.joints[1].name: 0.1, robot.joints[4].name: 4.0}

    def bound(cart_weight, posture_weight):
        c = Controller(robot, _free_stack(CartesianPosition(task="cartesian_position", stiffness=SOFT, weight=cart_weight),
                                          Posture(task="posture", weight=posture_weight)))
        c.set_posture(robot.q_home - 0.15)
        goal = c.reference("ee_A").pose.copy()
        goal[:3, 3] += (0.03, 0.02, -0.02)
        c.set_reference("ee_A", goal)
        return c

    plain = bound(1.0, 1.0)
    p = plain.problem(q, v)
    A, b = p.rows[0]
    # the rows' own coordinates, computed apart: J M⁻¹ of the tip (its reachable directions U
    # are a rotation of x, y, z on a 7-DOF arm) and the symmetric root of M⁻¹
    M = dyn.mass_matrix(q) if hasattr(dyn, "mass_matrix") else pin.crba(dyn.model, dyn.data, q)
    M = np.triu(M) + np.triu(M, 1).T
    JM = dyn.frame_jacobian(dyn.frame_id("ee_A"), q)[:3] @ np.linalg.inv(M)
    U = JM @ np.linalg.pinv(A[:3])
    np.testing.assert_allclose(U.T @ U, np.eye(3), atol=1e-8)
    w, V = np.linalg.eigh(M)
    S = V @ np.diag(w ** -0.5) @ V.T
    np.testing.assert_allclose(A[3:], S, atol=1e-9 * np.abs(S).max())
    target = U @ b[:3]
    x = bound(tuple(axes), pattern).step(q, v) - p.nle
    direct = _weighted_optimum([(JM, target, axes), (A[3:], b[3:], joints)], robot.dof)
    np.testing.assert_allclose(x, direct, rtol=1e-7, atol=1e-9 * np.abs(direct).max())
    # and against equal weights: x, the heavy axis, is met more closely, z, the light one, less
    equal = plain.step(q, v) - p.nle
    e_w, e_1 = np.abs(JM @ x - target), np.abs(JM @ equal - target)
    assert e_w[0] < 0.5 * e_1[0] and e_w[2] > e_1[2], (e_w, e_1)


def test_position_and_pen_axis_tasks_leave_free_what_they_do_not_hold(robots):
    from plugwork.control import CartesianPosition, PenAxis

    robot = robots["arm4_pen"]
    q, rest = robot.q_home, np.zeros(4)
    g = robot.dynamics.gravity(q)
    for task, free, held in (
            (CartesianPosition(task="cartesian_position"), ("roll", "yaw"), ("x",)),
            (PenAxis(task="pen_axis"), ("x", "yaw"), ("roll",))):
        c = Controller(robot, StackSpec(levels=((task,), PAPER_STACK.levels[1])))
        pose = c.reference("ee_A").pose.copy()
        moved = {"x": np.eye(4), "roll": np.eye(4), "yaw": np.eye(4)}
        moved["x"][0, 3] = 0.02
        moved["roll"][:3, :3] = pin.rpy.rpyToMatrix(0.2, 0, 0)
        moved["yaw"][:3, :3] = pin.rpy.rpyToMatrix(0, 0, 0.8)
        for name in free + held:
            goal = pose.copy()
            goal[:3, 3] += moved[name][:3, 3]
            goal[:3, :3] = pose[:3, :3] @ moved[name][:3, :3]
            c.set_reference("ee_A", goal)
            tau = c.step(q, rest)
            if name in free:
                np.testing.assert_allclose(tau, g, atol=1e-6, err_msg=f"{task.task}: {name}")
            else:
                assert np.abs(tau - g).max() > 0.2, (task.task, name)
    # the API's gains are the Cartesian impedance's: a position task keeps its own
    c = Controller(robot, StackSpec(levels=((CartesianPosition(task="cartesian_position", stiffness=(900.0,) * 3),),)))
    c.set_gains((100.0,) * 3 + (0, 0, 0), 0.7)
    assert c.cartesian_tasks[0].spec.stiffness[:3] == (900.0,) * 3 and c.gains() == ((), 0.0)


def test_weights_in_a_stack_file_are_checked_naming_the_field(tmp_path):
    for text, where in (
            ("levels:\n  - - {task: cartesian_impedance, weight: [1, 2]}\n", "levels.0.0.cartesian_impedance.weight"),
            ("levels:\n  - - {task: cartesian_position, weight: -1}\n", "levels.0.0.cartesian_position.weight"),
            ("levels:\n  - - {task: posture, weight: {'A_*': 0}}\n", "levels.0.0.posture.weight"),
            ("levels:\n  - - {task: pen_axis, stiffness: 0}\n", "levels.0.0.pen_axis.stiffness"),
            ("levels:\n  - - {task: cartesian_impedance, integral_limit: [-0.01, 0]}\n",
             "levels.0.0.cartesian_impedance.integral_limit"),
            ("levels:\n  - - {task: cartesian_position, integral_time: -1}\n",
             "levels.0.0.cartesian_position.integral_time")):
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(ControlError, match=rf"bad.yaml: {where}"):
            load_stack(bad)
    good = tmp_path / "good.yaml"
    good.write_text("levels:\n  - - {task: cartesian_position, frame: ee_A, weight: [4, 1, 1]}\n"
                    "    - {task: pen_axis, frame: ee_A, stiffness: 15}\n"
                    "    - {task: posture, weight: {'*': 0.5, '*_m2_joint': 2}}\n")
    spec = load_stack(good)
    assert [t.task for t in spec.levels[0]] == ["cartesian_position", "pen_axis", "posture"]
