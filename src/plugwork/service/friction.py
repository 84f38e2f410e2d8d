"""A joint unit's friction as the module panel draws it: the catalog's law for its module
type beside the law identified on this unit (the one the controller's feedforward uses), as
torque against speed. A person judges an identification by that picture: where the curves
part, and by how much at the speeds the joint runs at.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..catalog.schema import Friction
from ..catalog.units import FrictionEstimate
from ..identify import friction_model as FM
from ..model.robot import RobotModel
from .modes import Refused
from .schemas import FrictionLawOut, FrictionOut

if TYPE_CHECKING:
    from ..store import ModuleStore

CURVE_POINTS = 201  # speeds drawn, denser near zero where Coulomb's step and Stribeck's bump are


def friction_out(robot: RobotModel, serial: int, store: "ModuleStore | None" = None) -> FrictionOut:
    """The friction of the joint unit `serial` on `robot`; `store` (a ModuleStore) gives the
    identified law's spreads. A serial that is no joint unit of this robot is refused (404)."""
    joint = next((j for j in robot.joints if j.serial == serial), None)
    module = next((m for m in robot.modules.modules if m.serial == serial), None)
    if joint is None or module is None or module.description.joint is None:
        units = ", ".join(f"{j.serial} ({j.name})" for j in robot.joints)
        raise Refused(f"no joint unit with serial {serial} on this robot (its joint units: {units})", 404)
    catalog = module.description.joint.friction
    estimate = None
    if joint.friction_identified and store is not None:
        unit = store.parameters().get(serial)
        estimate = unit.friction if unit is not None else None
    identified = joint.friction if joint.friction_identified else None
    s = np.linspace(-1.0, 1.0, CURVE_POINTS)
    v = joint.velocity * np.sign(s) * s**2
    return FrictionOut(
        serial=serial, joint=joint.name, module=module.description.name, velocity=v.tolist(),
        catalog=_law(catalog, None), catalog_torque=_torque(catalog, v).tolist(),
        identified=None if identified is None else _law(identified, estimate),
        identified_torque=None if identified is None else _torque(identified, v).tolist())


def _torque(law: Friction, v: np.ndarray) -> np.ndarray:
    """The law's torque at speeds `v` with no load transmitted (the load term is then zero)."""
    return FM.torque(law.model_dump(), v, np.zeros_like(v), law.stribeck_velocity)


def _law(law: Friction, estimate: FrictionEstimate | None) -> FrictionLawOut:
    terms = estimate.terms if estimate is not None else tuple(t for t in FM.TERMS if t in FM.BASE or getattr(law, t))
    std = {} if estimate is None else {t: getattr(estimate, f"{t}_std") for t in FM.TERMS}
    return FrictionLawOut(**law.model_dump(), terms=list(terms), std=std)
