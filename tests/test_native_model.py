"""The model built directly from φ is the model Pinocchio's URDF parser makes of the written file."""

import random
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from plugwork.bus import build_virtual_bus
from plugwork.assembly.random_trees import random_assembly
from plugwork.catalog import load_catalog
from plugwork.catalog.library import DEFAULT_DIR
from plugwork.examples import example_names, load_example
from plugwork.model import build_robot
from plugwork.model.native import build_model
from plugwork.model.urdf import write_urdf


def _same_model(direct: pin.Model, parsed: pin.Model) -> None:
    assert list(direct.names) == list(parsed.names)  # joint order
    assert [(f.name, f.type, f.parentJoint, f.parentFrame) for f in direct.frames] == \
           [(f.name, f.type, f.parentJoint, f.parentFrame) for f in parsed.frames]
    for a, b in zip(direct.frames, parsed.frames):
        assert a.placement.isApprox(b.placement, 1e-12), a.name
        assert np.allclose(a.inertia.toDynamicParameters(), b.inertia.toDynamicParameters(), rtol=0, atol=1e-12), a.name
    for i in range(direct.njoints):
        assert direct.joints[i].shortname() == parsed.joints[i].shortname()
        assert direct.jointPlacements[i].isApprox(parsed.jointPlacements[i], 1e-12)
        assert np.allclose(direct.inertias[i].toDynamicParameters(), parsed.inertias[i].toDynamicParameters(), rtol=0, atol=1e-12)
    for field in ("lowerPositionLimit", "upperPositionLimit", "effortLimit", "velocityLimit", "damping", "friction"):
        assert np.array_equal(getattr(direct, field), getattr(parsed, field)), field
    assert direct == parsed  # and everything else Pinocchio compares


def _same_dynamics(direct: pin.Model, parsed: pin.Model, seed: int) -> None:
    rng = np.random.default_rng(seed)
    d1, d2 = direct.createData(), parsed.createData()
    for _ in range(3):
        q = pin.randomConfiguration(direct, np.full(direct.nq, -3.0), np.full(direct.nq, 3.0)) if direct.nq else np.zeros(0)
        v, a = rng.uniform(-1, 1, direct.nv), rng.uniform(-1, 1, direct.nv)
        tau = pin.rnea(direct, d1, q, v, a)
        assert np.allclose(tau, pin.rnea(parsed, d2, q, v, a), rtol=1e-12, atol=1e-12)
        assert np.allclose(pin.crba(direct, d1, q), pin.crba(parsed, d2, q), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", example_names())
def test_direct_model_equals_the_parsed_urdf_on_every_example(catalog, name):
    robot = build_robot(build_virtual_bus(load_example(name), catalog).snapshot(), catalog)
    parsed = pin.buildModelFromXML(robot.urdf)
    direct = build_model(robot.bodies, robot.name)
    _same_model(direct, parsed)
    _same_dynamics(direct, parsed, 0)
    # the robot's own dynamics are the direct model plus the catalog's rotor inertia
    parsed.armature = np.array([j.armature for j in robot.joints])
    assert robot.dynamics.model == parsed


@pytest.fixture(scope="module")
def with_linear_joint(tmp_path_factory):
    """The test catalog plus a prismatic joint module (the default family has none)."""
    folder = tmp_path_factory.mktemp("linear")
    text = (DEFAULT_DIR / "joint_straight_m.yaml").read_text()
    text = (text.replace("id: 1,", "id: 9,").replace("name: joint_straight_m", "name: joint_linear_m")
            .replace("type: revolute", "type: prismatic").replace("lower: -3.0, upper: 3.0", "lower: -0.1, upper: 0.1"))
    (folder / "joint_linear_m.yaml").write_text(text)
    return load_catalog([Path(__file__).parent / "data" / "extra_catalog", folder])


def test_direct_model_equals_the_parsed_urdf_on_random_trees(with_linear_joint):
    """200 random trees of up to 40 slaves, every module type of the extended catalog (a
    prismatic joint, hubs, several tools): the same joint order, frames, inertias, limits and
    dynamics."""
    extra_catalog = with_linear_joint
    built = prismatic = 0
    for seed in range(200):
        rng = random.Random(seed)
        robot = build_robot(build_virtual_bus(random_assembly(extra_catalog, rng.randint(1, 40), rng), extra_catalog).snapshot(),
                            extra_catalog)
        direct = build_model(robot.bodies, robot.name)
        parsed = pin.buildModelFromXML(write_urdf(robot.bodies, robot.name))
        _same_model(direct, parsed)
        _same_dynamics(direct, parsed, seed)
        built += robot.dof > 0
        prismatic += any(j.kind == "prismatic" for j in robot.joints)
    assert built > 150 and prismatic > 50
