"""Self-collision avoidance: the shapes, the pairs watched, the damper's rows, and a reference
driven into the robot's own base that stops at the safety distance."""

import numpy as np
import pinocchio as pin
import pytest

from conftest import EXAMPLES
from plugwork.control import PAPER_STACK, ControlError, Controller, StackSpec
from plugwork.control.trajectory import MinJerk
from plugwork.model.geometry import collision_model
from plugwork.model.urdf import write_urdf
from plugwork.sim import Plant, PlantConfig
from plugwork.sim.closed_loop import run

WITHOUT = PAPER_STACK.model_copy(update={"constraints": tuple(c for c in PAPER_STACK.constraints if c != "self_collision")})
SAFETY = PAPER_STACK.self_collision.safety


def _distances(model, geometry, q, every=True) -> dict:
    """Distance at q of each pair of shapes `geometry` holds (`every`: of every two shapes), by their names."""
    g = geometry.copy()
    if every:
        g.removeAllCollisionPairs()
        g.addAllCollisionPairs()
    gd = pin.GeometryData(g)
    pin.computeDistances(model, model.createData(), g, gd, q)
    names = [o.name for o in g.geometryObjects]
    return {frozenset((names[p.first], names[p.second])): r.min_distance
            for p, r in zip(g.collisionPairs, gd.distanceResults)}


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_shapes_are_those_pinocchio_parses_from_the_urdf(robots, name):
    robot = robots[name]
    model = robot.dynamics.model
    parsed = pin.buildGeomFromUrdfString(model, write_urdf(robot.bodies, "x"), pin.GeometryType.COLLISION)
    built = collision_model(robot.bodies, model)
    assert sorted(o.name for o in built.geometryObjects) == sorted(o.name for o in parsed.geometryObjects)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        a, b = _distances(model, built, q), _distances(model, parsed, q)
        assert a.keys() == b.keys()
        assert max(abs(a[k] - b[k]) for k in a) < 1e-9


def _random_states(robot, count, seed):
    rng = np.random.default_rng(seed)
    model = robot.dynamics.model
    for _ in range(count):
        yield rng.uniform(model.lowerPositionLimit, model.upperPositionLimit), rng.normal(0, 0.5, model.nv)


@pytest.mark.parametrize("name", ["arm5_pen", "two_arms"])
def test_a_rows_rate_is_the_rate_of_its_pairs_distance(robots, name):
    """J_d q̇ against central differences of coal's distance along q̇ (coal is exact to ~1e-6 m,
    so a step of 1e-3 rad·s)."""
    robot = robots[name]
    c = Controller(robot)
    model, data, a = c.model, c.data, c.avoidance
    compared = 0
    for q, v in _random_states(robot, 60, 4):
        pin.computeAllTerms(model, data, q, v)
        a.known[:] = -np.inf  # measure every pair
        Jd, d = a.rows(model, data, q, v)
        if not len(d):
            continue
        pairs = {round(x, 12): i for i, x in enumerate(d)}
        h = 1e-3
        after = _distances(model, a.geometry, pin.integrate(model, q, v * h))
        before = _distances(model, a.geometry, pin.integrate(model, q, -v * h))
        now = _distances(model, a.geometry, q)
        for key, dist in now.items():
            i = pairs.get(round(dist, 12))
            if i is None or dist < 0:
                continue
            rate = (after[key] - before[key]) / (2 * h)
            assert Jd[i] @ v == pytest.approx(rate, abs=2e-3, rel=0.05), key
            compared += 1
    assert compared >= 20


def test_the_known_distances_stay_below_the_true_ones_along_a_motion(robots):
    """Each pair's bound (the last measured distance less what the joints' motion could take
    off) never exceeds its distance, so a pair left unmeasured is never nearer than believed."""
    robot = robots["arm7_gripper"]
    c = Controller(robot)
    model, data, a = c.model, c.data, c.avoidance
    rng = np.random.default_rng(5)
    q = robot.q_home.copy()
    measured = 0
    for _ in range(400):
        q = np.clip(q + rng.normal(0, 0.02, model.nv), model.lowerPositionLimit, model.upperPositionLimit)
        pin.computeAllTerms(model, data, q, np.zeros(model.nv))
        a.rows(model, data, q, np.zeros(model.nv))
        truth = _watched_distances(model, a, q)
        assert np.all(a.known <= truth + 1e-9)
        measured += int(np.sum(np.isclose(a.known, truth)))
    assert measured < 400 * a.pairs / 2  # and most pairs were not measured at every step


def _watched_distances(model, a, q):
    gd = pin.GeometryData(a.geometry)
    pin.computeDistances(model, model.createData(), a.geometry, gd, q)
    return np.array([r.min_distance for r in gd.distanceResults])


@pytest.mark.parametrize("name", ["arm4_pen", pytest.param("arm5_pen", marks=pytest.mark.slow),
                                  pytest.param("arm7_gripper", marks=pytest.mark.slow)])
def test_a_reference_into_the_base_stops_at_the_safety_distance(robots, name):
    """The tip's reference goes to the top of the base at 0.2 m/s on the realistic plant: the
    arm folds onto itself and stops with every pair at the safety distance (1 cm, less 1 mm);
    without the constraint the same reference drives links 9-12 cm into each other."""
    robot = robots[name]
    closest = {}
    for label, spec in (("with", PAPER_STACK), ("without", WITHOUT)):
        c = Controller(robot, spec)
        plant = Plant(robot, PlantConfig())
        plant.reset(robot.q_home)
        f = c.frames[0]
        path = MinJerk.within(c.reference(f).pose[:3, 3], np.array([0.0, 0.0, 0.05]), 0.2, 1.0)
        log = run(c, plant, path.duration + 1.0, {f: path})
        model, shapes = robot.dynamics.model, robot.collision_shapes
        closest[label] = min(min(_distances(model, shapes.geometry, q, every=False).values()) for q in log.q[::20])
        if label == "with":
            assert log.fallback.sum() <= 5
            assert np.abs(log.v[-100:]).max() < 0.05  # it stopped there
    assert closest["with"] >= SAFETY - 1e-3, closest
    assert closest["without"] < 0.0, closest


def test_a_pair_touching_where_the_controller_is_bound_is_left_out_by_name(robots):
    """Parts that touch where the controller is bound (a pose found by a seeded search, two
    links folded into each other) are left as they are, named, and the controller steps
    without falling back."""
    robot = robots["arm4_pen"]
    model, geometry = robot.dynamics.model, robot.collision_shapes.geometry
    for q, _ in _random_states(robot, 2000, 6):
        near = [k for k, d in _distances(model, geometry, q, every=False).items() if d <= SAFETY]
        if near:
            break
    else:
        pytest.fail("no pose of 2000 brings two watched shapes together")
    c = Controller(robot)
    c.reshape(robot, q)
    named = {frozenset(pair) for pair in c.avoidance.left_out}
    touching = {frozenset(name.rsplit("_", 1)[0] for name in k) for k in near}
    assert touching <= named, (touching, named)
    c.step(q, np.zeros(robot.dof))
    assert c.status.mode == "qp", c.status.reason


def test_a_damper_whose_safety_is_beyond_its_influence_is_refused_by_field():
    with pytest.raises(ControlError, match="self_collision.*safety"):
        from plugwork.documents import validate

        validate(StackSpec, {"levels": [[{"task": "posture"}]], "self_collision": {"influence": 0.02, "safety": 0.03}},
                 "stack.yaml", ControlError)
