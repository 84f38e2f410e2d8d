"""The simulated world measures and acts as real modules do: quantised encoders, a velocity
estimated from them, torque sensors with offsets and noise, a cycle of delay, friction beyond
the estimator's law; `--plant ideal` is the model's own world, and a plant file is checked
key by key."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from plugwork.app.cli import main
from plugwork.app.options import plant_option
from plugwork.catalog.schema import Plant as PlantSection
from plugwork.examples import load_example
from plugwork.sim import PlantConfig
from plugwork.sim.friction import FrictionLaw
from plugwork.sim.rig import VirtualRig


def _rig(catalog, **overrides) -> VirtualRig:
    return VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(overrides=overrides))


def _held(rig: VirtualRig, steps: int) -> list:
    """The drives hold the arm where it is; the states they report, step by step."""
    out = []
    for _ in range(steps):
        rig.write(np.zeros(rig.robot.dof), np.ones(rig.robot.dof, dtype=bool))
        rig.advance()
        out.append(rig.read())
    return out


def test_encoders_read_in_steps_of_their_resolution_and_velocity_noise_is_as_configured(catalog):
    rig = _rig(catalog, encoder_bits=12, velocity_noise=0.01, velocity_filter_hz=100.0)
    states = _held(rig, 1500)[500:]  # settled on the drives' own loops
    step = 2 * np.pi / 2**12
    q = np.array([s.q for s in states])
    np.testing.assert_allclose(q / step, np.round(q / step), atol=1e-9)  # every reading on the grid
    truth, _ = rig.plant.joints()
    assert np.abs(q[-1] - truth).max() <= step / 2 + 1e-12  # and the nearest step to the truth
    v = np.array([s.v for s in states])
    assert 0.008 < v.std(axis=0).min() and v.std(axis=0).max() < 0.012  # at rest: the noise alone
    assert np.abs(v.mean(axis=0)).max() < 0.003


def test_the_ideal_plant_reports_its_exact_state(catalog):
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(profile="ideal"))
    state = _held(rig, 200)[-1]
    q, v = rig.plant.joints()
    np.testing.assert_array_equal(state.q, q)
    np.testing.assert_array_equal(state.v, v)
    np.testing.assert_array_equal(state.tau, rig.plant.applied)


def test_torque_sensors_have_their_units_offset_gain_and_noise(catalog):
    rig = _rig(catalog, torque_noise=0.05, torque_offset=0.2, torque_gain_error=0.02)
    tau, applied = [], []
    for _ in range(1000):
        rig.write(np.zeros(rig.robot.dof), np.ones(rig.robot.dof, dtype=bool))
        rig.advance()
        tau.append(rig.read().tau)
        applied.append(rig.plant.applied)
    errors = rig.plant.errors
    assert np.all(np.abs(errors.torque_offset) <= 0.2) and np.ptp(errors.torque_offset) > 0.01  # each unit its own
    assert np.all(np.abs(errors.torque_gain - 1) <= 0.02)
    # a second rig of the same units draws the same errors (they belong to the unit, not the run)
    np.testing.assert_array_equal(_rig(catalog, torque_noise=0.05, torque_offset=0.2, torque_gain_error=0.02).plant.errors.torque_offset,
                                  errors.torque_offset)
    residual = np.array(tau) - (errors.torque_gain * np.array(applied) + errors.torque_offset)
    assert 0.045 < residual.std(axis=0).min() and residual.std(axis=0).max() < 0.055
    assert np.abs(residual.mean(axis=0)).max() < 0.01


def test_a_torque_reference_acts_one_cycle_later_through_the_units_torque_constant(catalog):
    rig = _rig(catalog, delay_cycles=1, torque_constant_error=0.05)
    plant = rig.plant
    plant.reset(rig.robot.q_home)
    n = rig.robot.dof
    step = np.full(n, 3.0)
    plant.step(np.zeros(n))
    plant.step(step)
    np.testing.assert_array_equal(plant.applied, np.zeros(n))  # not yet
    plant.step(np.zeros(n))
    np.testing.assert_allclose(plant.applied, plant.errors.torque_constant * step)  # one cycle later
    assert np.all(np.abs(plant.errors.torque_constant - 1) <= 0.05) and not np.allclose(plant.errors.torque_constant, 1)
    direct = _rig(catalog, delay_cycles=0, torque_constant_error=0.0).plant
    direct.reset(rig.robot.q_home)
    direct.step(step)
    np.testing.assert_array_equal(direct.applied, step)


def test_the_friction_law_has_its_stribeck_bump_asymmetry_load_and_warming():
    sections = [PlantSection(stribeck_ratio=1.5, stribeck_velocity=0.1, coulomb_asymmetry=0.1, load_friction=0.02,
                             temperature_drift=-0.01)]
    law = FrictionLaw(np.array([2.0]), np.array([1.0]), sections, asymmetry=np.array([0.1]))
    _, at_rest = law.levels(np.array([0.0]), np.array([0.0]), 0.0)
    assert at_rest[0] == pytest.approx(1.5)  # static friction, 1.5 x Coulomb
    _, at_vs = law.levels(np.array([0.1]), np.array([0.0]), 0.0)
    assert at_vs[0] == pytest.approx(1.1 * (1 + 0.5 * np.exp(-1)))
    up = law.torque(np.array([2.0]), np.array([0.0]), 0.0)[0]
    down = law.torque(np.array([-2.0]), np.array([0.0]), 0.0)[0]
    assert -up == pytest.approx(2.0 * 2 + 1.1) and down == pytest.approx(2.0 * 2 + 0.9)  # 10 % more one way
    loaded = law.torque(np.array([2.0]), np.array([50.0]), 0.0)[0]
    assert loaded - up == pytest.approx(-0.02 * 50)
    warm = law.torque(np.array([2.0]), np.array([0.0]), 600.0)[0]
    assert warm / up == pytest.approx(0.9)  # ten minutes at -1 %/min


def test_static_friction_holds_a_joint_that_coulomb_friction_alone_would_let_go(catalog):
    """The base joint (vertical axis, no gravity) pushed with 1.25 x its Coulomb friction:
    with a Stribeck ratio of 1.5 it stays put, with none it turns."""
    def turned(ratio: float) -> float:
        rig = _rig(catalog, stribeck_ratio=ratio, coulomb_asymmetry=0.0, load_friction=0.0, temperature_drift=0.0,
                   delay_cycles=0, torque_constant_error=0.0)
        coulomb = rig.plant.law.coulomb[0]
        hold = np.ones(rig.robot.dof, dtype=bool)
        hold[0] = False
        tau = np.zeros(rig.robot.dof)
        tau[0] = 1.25 * coulomb
        start = rig.plant.joints()[0][0]
        for _ in range(500):
            rig.write(tau, hold)
            rig.advance()
        return abs(rig.plant.joints()[0][0] - start)

    assert turned(1.5) < 5e-4  # a creep of MuJoCo's friction constraint, a fraction of a mrad/s
    assert turned(1.0) > 1e-2


@pytest.mark.parametrize("key, bad", [
    ("encoder_bits", 4), ("velocity_filter_hz", 0), ("velocity_noise", -1), ("torque_noise", -0.1),
    ("torque_offset", -1), ("torque_gain_error", 0.7), ("delay_cycles", 20), ("torque_constant_error", 0.9),
    ("stribeck_ratio", 0.5), ("stribeck_velocity", 0), ("coulomb_asymmetry", 1.5), ("load_friction", 2),
    ("temperature_drift", 1), ("gear_stiffness", -1e4), ("gear_damping_ratio", 3), ("torque_nois", 0.1),
])
def test_every_key_of_a_plant_file_is_checked_and_named(tmp_path, key, bad):
    path = tmp_path / "plant.yaml"
    path.write_text(f"{key}: {bad}\n")
    with pytest.raises(argparse.ArgumentTypeError, match=rf"^{path}: {key}: "):
        plant_option(str(path))


def test_a_plant_file_sets_its_keys_for_every_module(tmp_path, catalog):
    path = tmp_path / "plant.yaml"
    path.write_text("encoder_bits: 14\ndelay_cycles: 2\n")
    profile, overrides = plant_option(str(path))
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(profile=profile, overrides=overrides))
    assert {s.encoder_bits for s in rig.plant.sections} == {14} and rig.plant.actuators.delay == 2
    assert {s.torque_noise for s in rig.plant.sections} == {0.04, 0.02}  # the rest as each module says


def test_a_bad_plant_option_exits_2_naming_the_file(tmp_path, capsys):
    path = tmp_path / "plant.yaml"
    path.write_text("delay_cycles: many\n")
    assert main(["sim", "--example", "arm4_pen", "--offset", "0,0,-0.02", "--plant", str(path)]) == 2
    assert f"{path}: delay_cycles:" in capsys.readouterr().err
    assert main(["sim", "--example", "arm4_pen", "--offset", "0,0,-0.02", "--plant", str(tmp_path / "none.yaml")]) == 2
    assert "neither realistic, ideal nor a file" in capsys.readouterr().err


def test_an_elastic_gear_deflects_by_what_it_transmits_and_its_sensor_reads_that(catalog):
    """gear_stiffness: a second state per joint. Held against gravity by a loop on the link's
    side, each gear deflects by the torque it transmits over its stiffness, the link-side
    torque sensor reads that torque (within its offset and noise), and the plant stays
    stable at the control rate (the gear's fast mode substepped); a rigid plant is one state
    per joint and one step per period, as before."""
    import pinocchio as pin

    from plugwork.sim import Plant

    rig = _rig(catalog)
    robot = rig.robot
    k = 2e4
    rigid = Plant(robot, PlantConfig(friction=False))
    elastic = Plant(robot, PlantConfig(overrides={"gear_stiffness": k}, friction=False))
    assert rigid.model.nv == robot.dof and rigid._substeps == 1
    assert elastic.model.nv == 2 * robot.dof and elastic._substeps > 1
    m, d = robot.dynamics.model, robot.dynamics.model.createData()
    q0 = robot.q_home
    for plant in (rigid, elastic):
        state = plant.reset(q0)
        for _ in range(3000):
            q, v = plant.joints()
            state = plant.step(pin.computeGeneralizedGravity(m, d, q) - 20.0 * v + 200.0 * (q0 - q))
        q, v = plant.joints()
        g = pin.computeGeneralizedGravity(m, d, q)
        assert np.abs(v).max() < 1e-3 and np.abs(q - q0).max() < 5e-3  # held, and stable
        # within the unit's sensor offset and gain error, and its torque constant's (the rigid
        # joint's sensor reads the motor's torque), and its noise
        bound = np.array([s.torque_offset for s in plant.sections]) + 0.05 * np.abs(g) + 0.1
        assert np.all(np.abs(state.tau - g) < bound), (state.tau, g)
    deflection = elastic.data.qpos[elastic.mqadr] - elastic.joints()[0]
    np.testing.assert_allclose(deflection * k, elastic.transmitted(), rtol=1e-6, atol=1e-6)  # at rest: damping adds 0
    np.testing.assert_allclose(elastic.transmitted(), g, atol=0.05)
