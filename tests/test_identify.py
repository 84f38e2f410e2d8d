"""Identification: on a plant whose true parameters are known (the demo's seeded error per
unit), the estimate finds them, stays physical, leaves what the data cannot see at the prior,
and follows the unit by serial into other robots."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from plugwork.app.cli import main
from plugwork.bench.identify import ERROR, friction_at_operating_point, identification_rig, true_friction
from plugwork.bus.backends import read_assembly
from plugwork.catalog.units import friction_torque
from plugwork.control import PAPER_STACK, Controller
from plugwork.errors import IdentificationError
from plugwork.examples import load_example
from plugwork.identify import Dataset, Workspace, design_excitation, excite, identify, identify_payload
from plugwork.identify.estimate import check_fit
from plugwork.identify.parameters import consistent, theta_of
from plugwork.model import build_robot, model_robot
from plugwork.sim.perturb import Payload
from plugwork.store import ModuleStore

EXCITATION_S = 12.0


@pytest.fixture(scope="module")
def identified():
    """The 5-DOF arm excited once on the demo's plant (friction off the catalog by up to 20 %)."""
    rig, rt, plugin = identification_rig()
    data = excite(rt, plugin, EXCITATION_S)
    return rig, rt.robot, data, identify(rt.robot, data)


def test_friction_is_found_within_10_percent_on_every_joint(identified):
    """On the realistic plant (Stribeck, asymmetry, load dependence, warming): the chosen law
    gives the plant's friction torque at each joint's operating point within 10 %."""
    rig, robot, data, result = identified
    found = friction_at_operating_point(rig, result, data)
    assert set(found) == {j.name for j in robot.joints}
    for joint, (true, identified_torque) in found.items():
        assert identified_torque == pytest.approx(true, rel=0.10), joint
    # and the catalog was off: this is not the prior coming back
    truth = true_friction(rig, ERROR)
    catalog = {j.name: (j.viscous, j.coulomb) for j in robot.joints}
    assert max(abs(truth[j][0] - catalog[j][0]) / catalog[j][0] for j in truth) > 0.05
    # the data chose more than viscous + Coulomb where the plant has more (the wrist's load is small)
    assert any(len(law) > 2 for law in result.friction_laws.values()), result.friction_laws


def test_residual_torque_on_held_out_data_falls_at_least_three_times(identified):
    *_, result = identified
    assert np.all(np.isfinite(result.rms_before)) and np.all(result.rms_after > 0)
    assert np.all(result.rms_after * 3 <= result.rms_before), (result.rms_before, result.rms_after)
    assert 0 < result.rank < result.parameters and np.isfinite(result.condition)


def test_every_identified_body_is_physically_consistent(identified):
    *_, result = identified
    bodies = [b for u in result.units.values() for b in u.bodies]
    assert len(bodies) >= 10
    for b in bodies:
        assert b.mass > 0
        assert consistent(theta_of(b.mass, np.array(b.com), b.inertia.matrix()), 0.0), b.part
        assert len(b.std) == 10 and all(s >= 0 for s in b.std)


def test_bodies_welded_to_the_world_keep_the_catalog(identified):
    _, robot, _, result = identified
    base = robot.bodies.bodies[0]
    assert base.serial not in result.units  # no torque ever depends on it: no record, the catalog stays


def test_what_the_data_cannot_see_stays_exactly_at_the_prior(identified):
    """Only the last joint moves: the bodies only other joints carry, and those joints'
    friction, keep their prior values to rounding."""
    _, robot, data, _ = identified
    n = robot.dof
    still = Dataset(np.tile(data.q[0], (len(data), 1)), np.zeros_like(data.v), np.zeros_like(data.a), data.tau.copy())
    still.q[:, n - 1], still.v[:, n - 1], still.a[:, n - 1] = data.q[:, n - 1], data.v[:, n - 1], data.a[:, n - 1]
    dyn = robot.dynamics
    still.tau[:] = [dyn.rnea(q, v, a) for q, v, a in zip(still.q, still.v, still.a)]
    result = identify(robot, still)
    assert result.still == [j.name for j in robot.joints[:-1]]
    last = robot.joints[-1].serial
    tool = next(c.tool for c in robot.chains)
    carried_by_last = {b.serial for b in robot.bodies.bodies if b.serial == last or b.name == tool}
    prior = {(b.serial, b.part): b for b in robot.bodies.bodies}
    for serial, unit in result.units.items():
        for est in unit.bodies:
            b = prior[(serial, est.part)]
            if serial in carried_by_last:
                continue
            assert est.mass == pytest.approx(b.mass, rel=1e-9, abs=1e-12)
            np.testing.assert_allclose(est.com, b.com, atol=1e-9)
            np.testing.assert_allclose(est.inertia.matrix(), b.inertia, atol=1e-9)
            assert est.identified == ()
        if unit.friction is not None:
            assert serial == last
    assert result.units[last].friction is not None


def test_data_that_cannot_identify_anything_is_refused(identified):
    _, robot, data, _ = identified
    with pytest.raises(IdentificationError, match="too few"):
        identify(robot, Dataset(data.q[:50], data.v[:50], data.a[:50], data.tau[:50]))
    frozen = Dataset(data.q, np.zeros_like(data.v), np.zeros_like(data.a), data.tau)
    with pytest.raises(IdentificationError, match="no joint moved"):
        identify(robot, frozen)


def test_a_payload_is_found_within_5_percent(identified, tmp_path):
    """A tool of unknown mass, picked up after the units were identified."""
    *_, result = identified
    store = ModuleStore(tmp_path / "modules.sqlite")
    store.identified("arm5", "full", result.units.values(), result.summary())
    _, rt, plugin = identification_rig(store, Payload(mass=0.6, com=(0.0, 0.0, 0.02)))
    assert rt.robot.identified  # the runtime took the identified units as its model
    payload = identify_payload(rt.robot, excite(rt, plugin, 8.0)).payload
    assert payload.mass == pytest.approx(0.6, rel=0.05)
    store.identified("arm5", "payload", [identify_payload(rt.robot, excite(rt, plugin, 8.0)).units.popitem()[1]], {})
    tool = next(b for b in rt.robot.bodies.bodies if b.name == rt.robot.chains[0].tool)
    assert store.parameters()[tool.serial].payload.mass == pytest.approx(0.6, rel=0.05)


def test_parameters_follow_the_unit_into_another_robot(identified, catalog, tmp_path):
    """The wrist identified in the 5-DOF arm is used, by serial, in a 4-DOF arm built with it;
    a unit without a record, or whose record is of another module type, uses the catalog."""
    _, robot5, _, result = identified
    store = ModuleStore(tmp_path / "modules.sqlite")
    store.identified("arm5", "full", result.units.values(), result.summary())
    wrist = robot5.joints[-1].serial
    units = store.parameters()
    arm4 = load_example("arm4_pen")
    # the 4-DOF arm's wrist is the 5-DOF arm's last joint unit; its pen is a unit never identified
    serials = {"wrist": wrist, "pen": 4242}
    arm4 = arm4.model_copy(update={"modules": tuple(m.model_copy(update={"serial": serials[m.name]}) if m.name in serials
                                                    else m for m in arm4.modules)})
    reading = read_assembly(arm4, catalog)
    plain = build_robot(reading.snapshot, catalog, mounts=reading.mounts)
    robot4 = build_robot(reading.snapshot, catalog, mounts=reading.mounts, units=units)
    assert wrist in robot4.identified
    est = {b.part: b for b in units[wrist].bodies}
    for b, b0 in zip(robot4.bodies.bodies, plain.bodies.bodies):
        if b.serial == wrist:
            assert b.mass == pytest.approx(est[b.part].mass) and b.mass != pytest.approx(b0.mass, rel=1e-6)
        elif b.serial not in units:
            assert b.mass == b0.mass
    j = next(j for j in robot4.joints if j.serial == wrist)
    assert j.friction_identified and (j.viscous, j.coulomb) == (units[wrist].friction.viscous, units[wrist].friction.coulomb)
    assert "(identified parameters)" in robot4.summary()
    assert any(s["identified"] for s in robot4.network_json()["slaves"])
    # a record of another module type on that serial is not used
    other = {wrist: units[wrist].model_copy(update={"product_code": units[wrist].product_code ^ 0x100})}
    assert build_robot(reading.snapshot, catalog, mounts=reading.mounts, units=other).identified == ()


def test_friction_feedforward_is_the_identified_friction(identified):
    """With identified friction the controller adds exactly the identified law at v (less its
    load term, which needs the torque being computed); without, nothing."""
    _, robot5, _, result = identified
    plain = Controller(robot5, PAPER_STACK)
    with_friction = model_robot(robot5.network, robot5.modules, units=result.units)
    ctl = Controller(with_friction, PAPER_STACK)
    q, v = with_friction.q_home + 0.1, np.linspace(-0.4, 0.4, with_friction.dof)
    law = {t: np.array([getattr(j.friction, t) for j in with_friction.joints])
           for t in ("viscous", "coulomb", "stribeck", "stribeck_velocity", "offset")}
    assert law["offset"].any()  # the identified law has more than viscous + Coulomb here
    expected = friction_torque(law["viscous"], law["coulomb"], v, law["stribeck"], law["stribeck_velocity"], law["offset"])
    np.testing.assert_allclose(ctl.friction(v), expected)
    g_with = ctl.gravity_compensation(q, v, 0.0)
    no_feedforward = dataclasses.replace(with_friction, joints=tuple(
        dataclasses.replace(j, friction_identified=False) for j in with_friction.joints))
    g_without = Controller(no_feedforward, PAPER_STACK).gravity_compensation(q, v, 0.0)
    np.testing.assert_allclose(g_with - g_without, expected, atol=1e-9)
    assert not plain.friction(v).any()


def test_the_excitation_stays_within_limits_and_the_workspace(robots):
    robot = robots["arm5_pen"]
    ws = Workspace()
    ex = design_excitation(robot, robot.q_home, 14.0, seed=3, workspace=ws)
    again = design_excitation(robot, robot.q_home, 14.0, seed=3, workspace=ws)
    np.testing.assert_array_equal(ex.a, again.a)  # deterministic for a seed
    t = np.linspace(0, ex.duration, 3000)
    q, v, a = ex.sample(t)
    lo = np.array([j.lower for j in robot.joints]) + ws.margin
    hi = np.array([j.upper for j in robot.joints]) - ws.margin
    assert (q >= lo - 1e-9).all() and (q <= hi + 1e-9).all()
    assert (np.abs(v) <= ws.speed * np.array([j.velocity for j in robot.joints]) * 1.05).all()
    np.testing.assert_allclose(q[0], robot.q_home, atol=1e-12)
    np.testing.assert_allclose(q[-1], robot.q_home, atol=1e-9)
    np.testing.assert_allclose(v[[0, -1]], 0, atol=1e-9)
    assert np.abs(q - robot.q_home).max() > 0.2  # it does move
    import pinocchio as pin

    model = robot.dynamics.model
    data = model.createData()
    for qi in q[::20]:
        pin.framesForwardKinematics(model, data, qi)
        assert min(data.oMf[i].translation[2] for i in range(len(model.frames))
                   if model.frames[i].parentJoint > 1) >= ws.z_min - 1e-9
    with pytest.raises(IdentificationError, match="too short"):
        design_excitation(robot, robot.q_home, 3.0)


@pytest.mark.slow
def test_identify_and_modules_commands(tmp_path, capsys):
    store = tmp_path / "modules.sqlite"
    args = ["identify", "--example", "arm4_pen", "--duration", "8", "--model-error", "0.05", "--store", str(store)]
    assert main([*args, "--out", str(tmp_path / "id"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["dof"] == 4 and len(report["rms_after_nm"]) == 4
    assert all(a * 3 <= b for a, b in zip(report["rms_after_nm"], report["rms_before_nm"]))
    assert (tmp_path / "id" / "fit.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((tmp_path / "id" / "identification.json").read_text())["units"]
    assert main(["modules", "--store", str(store), "--json"]) == 0
    units = json.loads(capsys.readouterr().out)["units"]
    assert [u["serial"] for u in units] == sorted(u["serial"] for u in units) and len(units) == 8
    assert sum(u["identified"] for u in units) == 7  # every unit but the base
    assert all(u["operation_s"] > 0 and u["robots"] for u in units)
    wrist = max(u["serial"] for u in units if u["module"].startswith("joint"))
    assert main(["modules", str(wrist), "--store", str(store)]) == 0
    shown = capsys.readouterr().out
    assert f"serial {wrist}: joint_elbow_m" in shown and "friction: viscous" in shown and "full on" in shown
    assert main(["modules", "--store", str(store), "--forget", str(wrist)]) == 0
    assert str(wrist) in capsys.readouterr().out
    assert main(["modules", str(wrist), "--store", str(store), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["parameters"] is None
    # a second identification starts from the first (the store is its prior) and says so
    assert main([*args, "--out", str(tmp_path / "id2")]) == 0
    assert "with identified parameters already" in capsys.readouterr().err


def test_samples_around_lost_or_late_cycles_are_left_out():
    """Cycles 300 and 301 did not come (the drives held), cycle 700 was 0.6 ms late: the
    samples around them, and the filter's transient at the ends and around the gap, are not
    used; the others are, with the velocity and acceleration of the filtered positions."""
    from plugwork.identify.filtering import gap_reach, settle_samples

    n, period = 1000, 1e-3
    cycles = np.array([k for k in range(n) if k not in (300, 301)])
    stamps = cycles * period
    stamps[cycles >= 700] += 0.6e-3
    t = cycles * period
    q = (5.0 * t**2)[:, None]  # 10 rad/s² all along
    tau = np.full((len(cycles), 1), 2.0)
    data = Dataset.from_log(q, np.gradient(q, period, axis=0), tau, stamps, cycles, period, every=1)
    kept = set(np.rint(np.sqrt(data.q[:, 0] / 5.0) / period).astype(int).tolist())
    edge, reach = settle_samples(period), gap_reach(period)
    assert 100 < reach < 150  # the filter's step response within 1 %: 120 ms
    assert not kept & {698, 699, 700, 701}  # around the late cycle
    assert not kept & set(range(300 - reach, 302 + reach))  # around the lost ones
    assert not kept & (set(range(edge)) | set(range(n - edge, n)))
    assert {120, 450, 650, 750} <= kept
    np.testing.assert_allclose(data.a, 10.0, rtol=0.02)
    np.testing.assert_allclose(data.v[:, 0], 10.0 * np.sqrt(data.q[:, 0] / 5.0), rtol=0.01)
    np.testing.assert_allclose(data.tau, 2.0)


def test_a_stalled_master_is_a_gap_not_one_cycle():
    """The master stalled for 20 ms after row 300 and counted one cycle; the drives ran on. The
    20 ms are a gap on the robot's grid, the filter's reach around it is left out, and the
    accelerations elsewhere are the robot's (counted as one cycle, the filter spread an
    acceleration of thousands of rad/s² over 100 ms either side)."""
    from plugwork.identify.filtering import gap_reach

    period, n, stall = 1e-3, 900, 19
    t = np.arange(n) * period
    t[301:] += stall * period
    q = (5.0 * t**2)[:, None]
    data = Dataset.from_log(q, 10.0 * t[:, None], np.full((n, 1), 2.0), t, np.arange(n), period, every=1)
    when = np.sqrt(data.q[:, 0] / 5.0)
    reach = gap_reach(period)
    assert not ((when > (300 - reach + 0.5) * period) & (when < (301 + stall + reach - 0.5) * period)).any()
    assert ((when > 0.07) & (when < 0.17)).sum() > 90 and ((when > 0.46) & (when < 0.56)).sum() > 90
    np.testing.assert_allclose(data.a, 10.0, rtol=0.02)


def test_the_filter_takes_encoder_quantisation_out_of_the_accelerations():
    """A 19-bit encoder on a slow sine: raw second differences are off by tens of rad/s²,
    the filtered ones by a few hundredths, with no lag."""
    from plugwork.identify.filtering import settle_samples

    period, n = 1e-3, 4000
    t = np.arange(n) * period
    w = 2 * np.pi * 0.5
    step = 2 * np.pi / 2**19
    q = np.round(0.5 * np.sin(w * t) / step) * step
    truth_v, truth_a = 0.5 * w * np.cos(w * t), -0.5 * w**2 * np.sin(w * t)
    data = Dataset.from_log(q[:, None], truth_v[:, None], np.zeros((n, 1)), t, np.arange(n), period, every=1)
    edge = settle_samples(period)
    assert len(data) == n - 2 * edge  # every sample but the filter's transient at the ends
    inner = slice(edge, n - edge)
    assert np.abs(np.diff(q, 2) / period**2 - truth_a[1:-1]).max() > 5.0
    assert np.abs(data.a[:, 0] - truth_a[inner]).max() < 0.05
    assert np.abs(data.v[:, 0] - truth_v[inner]).max() < 1e-3


def test_a_fit_worse_than_the_model_is_not_kept(identified):
    *_, result = identified
    assert check_fit(result) == "improved"  # the real one is better on every joint
    worse = dataclasses.replace(result, verdict=["better", "worse", *result.verdict[2:]])
    with pytest.raises(IdentificationError, match=r"worse than the model's own on joint\(s\) 2 .*beyond the noise"):
        check_fit(worse)


def test_worse_means_worse_by_more_than_the_noise_not_only_certainly_worse():
    """Held-out residuals of a quiet world (a perfect catalog, no sensor noise): an RMS grown
    from 0.010 to 0.014 N m over thousands of samples is statistically certain but smaller
    than the joint's own residual noise (0.010): the same fit, not a refusal; grown to 0.030,
    it is worse. Getting better needs no more than the statistics."""
    from plugwork.identify.estimate import _verdict

    rng = np.random.default_rng(3)
    r = rng.normal(0, 0.010, 4000)
    noise = np.array([0.010])
    joints, kept = np.zeros(4000, dtype=int), np.ones(4000, dtype=bool)

    def verdict(scale: float) -> str:
        return _verdict(r**2, (scale * r) ** 2, joints, kept, 1, 5, noise)[0][0]

    assert verdict(1.4) == "same" and verdict(3.0) == "worse" and verdict(0.9) == "better"


@pytest.mark.slow
def test_a_loop_with_many_late_cycles_excites_again_until_enough_samples_are_usable():
    """Every sixth cycle late leaves one sample in six usable: the excitation runs again on
    other trajectories until it has enough, says so, and the fit on them holds; a loop whose
    every cycle is late is refused, naming why."""
    import itertools

    _, rt, plugin = identification_rig()
    calls = itertools.count()
    plugin.clock = lambda: (k := next(calls)) * rt.period + (0.5 * rt.period if k % 6 == 0 else 0.0)
    notes: list[str] = []
    data = excite(rt, plugin, 6.0, note=notes.append)
    assert len(notes) == 2 and "exciting again (3/4)" in notes[-1], notes
    assert 500 <= len(data) <= 650
    result = identify(rt.robot, data)
    assert check_fit(result) == "improved" and "worse" not in result.verdict, result.verdict
    assert np.all(result.rms_after < result.rms_before), (result.rms_before, result.rms_after)

    plugin.clock = lambda: 2 * next(calls) * rt.period
    with pytest.raises(IdentificationError, match="only 0 usable samples in 4 excitations of 6 s: most cycles were late"):
        excite(rt, plugin, 6.0)


def test_a_model_the_data_cannot_improve_is_confirmed_not_refused(identified):
    """Torques that are the model's own plus sensor noise: the fit changes nothing beyond the
    noise, so the result is a confirmation (stored, exit 0), not a refusal."""
    _, robot, data, _ = identified
    rng = np.random.default_rng(5)
    law = np.array([[getattr(j.friction, t) for t in ("viscous", "coulomb")] for j in robot.joints])
    model_tau = np.array([robot.dynamics.rnea(q, v, a) for q, v, a in zip(data.q, data.v, data.a)])
    model_tau += law[:, 0] * data.v + law[:, 1] * data.sign
    noisy = dataclasses.replace(data, tau=model_tau + rng.normal(0, 0.01, model_tau.shape))
    result = identify(robot, noisy)
    assert result.verdict == ["same"] * robot.dof, (result.verdict, result.rms_before, result.rms_after)
    assert check_fit(result) == "confirmed"
    result.outcome = "confirmed"
    assert "confirmed: the model fits the held-out data as well" in result.table(tuple(j.name for j in robot.joints))
