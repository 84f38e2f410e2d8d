"""What is known of one physical unit beyond its catalog type: parameters identified on a
robot, kept by the unit's serial so that they follow it into every robot it is bolted into.

The catalog stays the default: a unit without a record, or a body or joint a record does
not cover, keeps the catalog's values.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from .schema import Inertia, Length, _Strict

#: a joint's Coulomb friction is smoothed as coulomb·tanh(v / FRICTION_SMOOTHING) near zero speed
FRICTION_SMOOTHING = 0.01  # rad/s


def friction_torque(viscous, coulomb, v: np.ndarray) -> np.ndarray:
    """The smooth joint friction model that identification fits and the controller compensates."""
    return viscous * v + coulomb * np.tanh(v / FRICTION_SMOOTHING)


class BodyEstimate(_Strict):
    """One body's inertial parameters as identified (about its CoM, in the body frame)."""

    part: str = Field(description="the body's name in the module's description")
    mass: float = Field(gt=0)
    com: tuple[Length, Length, Length]
    inertia: Inertia
    std: tuple[float, ...] = Field(description="posterior standard deviation of the 10 dynamic parameters "
                                               "(m, m·c, inertia about the body origin: xx xy yy xz yz zz)")
    identified: tuple[str, ...] = Field((), description="the dynamic parameters the data determined")


class FrictionEstimate(_Strict):
    """A joint unit's identified viscous and Coulomb friction, with their spreads."""

    viscous: float = Field(ge=0, description="N m s/rad")
    coulomb: float = Field(ge=0, description="N m")
    viscous_std: float = Field(ge=0)
    coulomb_std: float = Field(ge=0)


class PayloadEstimate(_Strict):
    """A load the tool holds, as a point mass in the tool body's frame."""

    mass: float = Field(gt=0)
    com: tuple[Length, Length, Length]
    mass_std: float = Field(ge=0)


class UnitParameters(_Strict):
    """The identified parameters of one unit (a module, by its SII serial)."""

    serial: int = Field(ge=0, le=0xFFFFFFFF)
    product_code: int = Field(ge=0, le=0xFFFFFFFF, description="the module type they were identified on")
    bodies: tuple[BodyEstimate, ...] = ()
    friction: FrictionEstimate | None = None
    payload: PayloadEstimate | None = None
