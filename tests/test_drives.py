"""The joint modules' own controllers: follow the master, hold without one, take over bumplessly."""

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
