"""The joint modules' own controllers: follow the master, hold without one, take over bumplessly."""

import math

import numpy as np

from plugwork.examples import load_example
from plugwork.sim import PlantConfig
from plugwork.sim.drives import Drives
from plugwork.sim.rig import VirtualRig


def _steps(rig, n, hold):
    q0 = rig.plant.joints()[0]
    worst = 0.0
    for _ in range(n):
        rig.write(np.zeros(rig.robot.dof), hold)
        rig.advance()
        worst = max(worst, float(np.abs(rig.plant.joints()[0] - q0).max()))
    return worst


def test_a_rig_powers_up_holding_and_holds_under_full_load(catalog):
    rig = VirtualRig(load_example("arm7_gripper"), catalog, PlantConfig())
    assert rig.drives.holding.all()
    # nobody commands the drives for 3 s: the arm stays where it is (the shoulder carries ~40 N m)
    assert _steps(rig, 3000, np.ones(7, dtype=bool)) < 2e-3


def test_without_hold_the_arm_falls(catalog):
    """The check above could not pass by accident: the same arm with drives that follow a
    zero torque falls by far more."""
    rig = VirtualRig(load_example("arm7_gripper"), catalog, PlantConfig())
    assert _steps(rig, 300, np.zeros(7, dtype=bool)) > 0.05


def test_taking_over_is_bumpless_both_ways():
    d = Drives(2)
    q, v = np.array([0.1, -0.2]), np.zeros(2)
    # following: the reference goes through untouched
    np.testing.assert_array_equal(d.torque(np.array([5.0, -3.0]), np.zeros(2, bool), q, v, 1e-3), [5.0, -3.0])
    # the master goes quiet: the first held torque is the one the drive was applying
    held = d.torque(np.zeros(2), np.ones(2, bool), q, v, 1e-3)
    np.testing.assert_allclose(held, [5.0, -3.0])
    np.testing.assert_array_equal(d.target, q)
    # a drive pushed off its target pushes back
    pushed = d.torque(np.zeros(2), np.ones(2, bool), q + 0.01, v, 1e-3)
    assert np.all(pushed < held)
    # the master is back: its reference again, at once
    np.testing.assert_array_equal(d.torque(np.array([1.0, 2.0]), np.zeros(2, bool), q, v, 1e-3), [1.0, 2.0])


def test_drives_that_stay_keep_their_hold_across_a_change(catalog):
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig())
    _steps(rig, 200, np.ones(4, dtype=bool))
    before = dict(zip(rig.serials, rig.drives.target))
    rig.insert("extra", "joint_elbow_m", "fore_link", "output")
    after = dict(zip(rig.serials, rig.drives.target))
    assert all(after[s] == before[s] for s in before)
    # the new module powers up holding where it is; the arm barely moves while it is built up
    assert _steps(rig, 1000, np.ones(5, dtype=bool)) < 1e-3


def _track(catalog, drive_loop: bool):
    """The base joint of the 5-DOF arm tracks a sine with the model's computed torque and weak
    joint gains: whatever friction the drive leaves shows as tracking error."""
    from plugwork.sim.plant import Plant

    # the model's world: the error measured is the friction the drive leaves, nothing else
    config = PlantConfig(profile="ideal", drive_loop=drive_loop)
    rig = VirtualRig(load_example("arm5_pen"), catalog, config)
    robot, plant = rig.robot, Plant(rig.robot, config)
    q0 = robot.q_home
    v0 = np.zeros(robot.dof)
    v0[0] = 1.0  # on the trajectory from the start
    state = plant.reset(q0, v0)
    dyn = robot.dynamics
    worst, sensed, sent = 0.0, [], []
    for k in range(3000):
        t = k * plant.dt
        qd = q0.copy()
        qd[0] += 0.5 * math.sin(2 * t)
        vd = np.zeros(robot.dof)
        vd[0] = math.cos(2 * t)
        ad = np.zeros(robot.dof)
        ad[0] = -2 * math.sin(2 * t)
        tau = dyn.rnea(state.q, state.v, ad + 25.0 * (qd - state.q) + 10.0 * (vd - state.v))
        state = plant.step(tau)
        sent.append(tau)
        sensed.append(state.tau)
        if k > 500:
            worst = max(worst, abs(state.q[0] - qd[0]))
    return worst, np.array(sent), np.array(sensed)


def test_the_drives_torque_loop_compensates_friction_down_to_a_residual(catalog):
    without, _, _ = _track(catalog, False)
    with_loop, sent, sensed = _track(catalog, True)
    assert without > 0.01  # friction alone makes the weak loop lag by centiradians
    assert with_loop * 5 < without, (with_loop, without)
    # the measured (link) torque comes back in the joint state: the reference, with the sensor's noise
    err = sensed[1:] - sent[:-1]
    assert 0.005 < np.std(err) < 0.1 and abs(np.mean(err)) < 0.02


def test_the_torque_loop_is_off_by_default_and_changes_nothing_then(catalog):
    assert VirtualRig(load_example("arm4_pen"), catalog).plant.loops is None
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(profile="ideal"))
    rig.write(np.full(4, 3.0))
    rig.advance()
    np.testing.assert_array_equal(rig.read().tau, np.full(4, 3.0))  # measured = applied, as before
