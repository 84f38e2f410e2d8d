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


def friction_torque(viscous, coulomb, v: np.ndarray, stribeck=0.0, stribeck_velocity=1.0, offset=0.0) -> np.ndarray:
    """The smooth joint friction that the controller compensates: viscous, Coulomb, static
    friction above Coulomb's falling off with speed, and a direction's extra while moving."""
    sign = np.tanh(v / FRICTION_SMOOTHING)
    return (viscous * v + coulomb * sign + stribeck * sign * np.exp(-((v / stribeck_velocity) ** 2))
            + offset * np.abs(sign))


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
    """A joint unit's identified friction law, with its spreads: viscous and Coulomb always,
    and the terms the data chose (identify.friction_model)."""

    viscous: float = Field(ge=0, description="N m s/rad")
    coulomb: float = Field(ge=0, description="N m")
    viscous_std: float = Field(ge=0)
    coulomb_std: float = Field(ge=0)
    terms: tuple[str, ...] = Field(("viscous", "coulomb"), description="the law's terms, as the data chose them")
    offset: float = Field(0.0, description="N m while moving: a sensor's offset or a direction's extra friction")
    offset_std: float = Field(0.0, ge=0)
    stribeck: float = Field(0.0, ge=0, description="N m of static friction above Coulomb's")
    stribeck_std: float = Field(0.0, ge=0)
    stribeck_velocity: float | None = Field(None, gt=0, description="rad/s: where it has fallen by 1/e")
    load: float = Field(0.0, ge=0, description="N m of friction per N m transmitted")
    load_std: float = Field(0.0, ge=0)


class ActuatorEstimate(_Strict):
    """What a joint unit's drive gives for what it is told (identify.actuators): its torque
    gain as its own sensor sees it, and that sensor's offset."""

    gain: float = Field(gt=0.5, lt=2.0, description="N m measured per N m sent")
    gain_std: float = Field(ge=0)
    sensor_offset: float = Field(description="N m the torque sensor reads at zero torque")
    delay_cycles: int = Field(ge=0, description="cycles from a reference to the torque it gives (the bus's)")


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
    actuator: ActuatorEstimate | None = None
    payload: PayloadEstimate | None = None
