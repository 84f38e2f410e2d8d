"""The stack spec: ordered priority levels of tasks, plus constraints (a YAML file).

Nothing in a spec names a robot's links or sizes: tasks refer to semantic frames
(``ee_A``, or ``ee_*`` for every chain tip), so one spec fits every robot built.
"""

from __future__ import annotations

from fnmatch import fnmatchcase
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..documents import read_document, validate
from ..errors import PlugworkError


class ControlError(PlugworkError):
    """A stack spec that does not validate, or does not fit the robot it is bound to."""


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _positive(weight, rows: int | None = None):
    """A task's weight: one value, or one per row (`rows` of them), every one above 0."""
    values = weight.values() if isinstance(weight, dict) else weight if isinstance(weight, tuple) else (weight,)
    if any(not w > 0 for w in values):
        raise ValueError("every weight must be > 0 (a task that should not count belongs on a lower level)")
    if rows is not None and isinstance(weight, tuple) and len(weight) != rows:
        raise ValueError(f"one weight, or {rows} (one per axis)")
    return weight


class CartesianImpedance(_Spec):
    """Cartesian impedance on a frame (or every chain tip): stiffness per axis, damping ratio, desired mass."""

    task: Literal["cartesian_impedance"]
    frame: str = Field("ee_*", description="semantic frame; ee_* = one task per chain tip")
    stiffness: tuple[float, float, float, float, float, float] = Field(
        (2500.0, 2500.0, 2500.0, 20.0, 20.0, 0.0),
        description="x, y, z (N/m, base axes) and roll, pitch, yaw (N m/rad, about the frame's own axes); 0 frees an axis",
    )
    damping_ratio: float = Field(0.7, gt=0)
    desired_mass: Literal["task"] | tuple[float, float, float, float, float, float] = Field(
        "task", description="'task': the arm's own Λ(q) (no force sensing needed); or six diagonal values"
    )
    weight: float | tuple[float, ...] = Field(
        1.0, description="against the other tasks of its level: one value, or six (x, y, z, roll, pitch, yaw)")
    integral_time: float = Field(0.15, ge=0, description="s: the integral term's time (0: none), so that a pose is "
                                 "reached against friction the stiffness alone cannot beat")
    integral_limit: tuple[float, float] = Field((0.01, 0.0), description="the most the integral term may add to "
                                                "the error: m (position), rad (orientation; none by default: on an "
                                                "arm with fewer joints than the task has axes, integrals on axes "
                                                "it cannot all hold fight each other)")
    integral_band: tuple[float, float] = Field((0.001, 0.01), description="errors beyond this (m, rad) are "
                                               "integrated as this much: a reference step or a push winds up little")

    @field_validator("integral_limit", "integral_band")
    @classmethod
    def _integral(cls, v):
        if any(not x >= 0 for x in v):
            raise ValueError("values must be >= 0 (m, rad)")
        return v

    @field_validator("stiffness")
    @classmethod
    def _stiffness(cls, v):
        if any(k < 0 for k in v) or not any(v):
            raise ValueError("stiffness values must be >= 0 and at least one > 0")
        return v

    @field_validator("weight")
    @classmethod
    def _weight(cls, v):
        return _positive(v, 6)

    def impedance(self) -> "CartesianImpedance":
        """The Cartesian impedance this task is (itself)."""
        return self

    def axis_weights(self) -> np.ndarray:
        """The weight of each of the six axes."""
        return np.broadcast_to(np.asarray(self.weight, float), (6,)).copy()


class CartesianPosition(_Spec):
    """The frame's position only, its orientation free: Cartesian impedance on x, y, z."""

    task: Literal["cartesian_position"]
    frame: str = Field("ee_*", description="semantic frame; ee_* = one task per chain tip")
    stiffness: tuple[float, float, float] = Field((2500.0, 2500.0, 2500.0), description="x, y, z (N/m, base axes)")
    damping_ratio: float = Field(0.7, gt=0)
    weight: float | tuple[float, ...] = Field(1.0, description="one value, or three (x, y, z)")
    integral_time: float = Field(0.15, ge=0, description="s: the integral term's time (0: none), as cartesian_impedance's")

    @field_validator("stiffness")
    @classmethod
    def _stiffness(cls, v):
        if any(not k > 0 for k in v):
            raise ValueError("stiffness values must be > 0 (a free axis: use cartesian_impedance)")
        return v

    @field_validator("weight")
    @classmethod
    def _weight(cls, v):
        return _positive(v, 3)

    def impedance(self) -> CartesianImpedance:
        """The same task as a Cartesian impedance with the angular axes free."""
        w = np.broadcast_to(np.asarray(self.weight, float), (3,))
        return CartesianImpedance(task="cartesian_impedance", frame=self.frame, stiffness=(*self.stiffness, 0.0, 0.0, 0.0),
                                  damping_ratio=self.damping_ratio, weight=(*map(float, w), 1.0, 1.0, 1.0),
                                  integral_time=self.integral_time)


class PenAxis(_Spec):
    """Keep the tool's Z axis (a pen's) where the reference has it: only its tilt counts, the
    twist about it and the position are free."""

    task: Literal["pen_axis"]
    frame: str = Field("ee_*", description="semantic frame; ee_* = one task per chain tip")
    stiffness: float = Field(20.0, gt=0, description="N m/rad against a tilt of the axis")
    damping_ratio: float = Field(0.7, gt=0)
    weight: float = Field(1.0, gt=0, description="against the other tasks of its level")

    def impedance(self) -> CartesianImpedance:
        """The same task as a Cartesian impedance on roll and pitch, yaw free."""
        k = self.stiffness
        return CartesianImpedance(task="cartesian_impedance", frame=self.frame, stiffness=(0.0, 0.0, 0.0, k, k, 0.0),
                                  damping_ratio=self.damping_ratio, weight=self.weight)


class Posture(_Spec):
    """Pulls towards the home state, or towards the measured joints after a reshape while
    running (so a reshape causes no torque jump); `Controller.set_posture` moves it."""

    task: Literal["posture"]
    stiffness: float = Field(30.0, gt=0, description="N m/rad on every joint")
    damping_ratio: float = Field(0.7, gt=0)
    weight: float | dict[str, float] = Field(
        1.0, description="against the other tasks of its level: one value, or by joint-name pattern "
                         "({'A_*': 1, '*_m9_joint': 0.1}; the last pattern that matches a joint wins, others 1)")

    @field_validator("weight")
    @classmethod
    def _weight(cls, v):
        return _positive(v)

    def joint_weights(self, joints: list[str]) -> np.ndarray:
        """The weight of each joint, by name."""
        if not isinstance(self.weight, dict):
            return np.full(len(joints), float(self.weight))
        out = np.ones(len(joints))
        for pattern, w in self.weight.items():
            out[[fnmatchcase(j, pattern) for j in joints]] = w
        return out


CartesianTaskSpec = Union[CartesianImpedance, CartesianPosition, PenAxis]
Task = Annotated[Union[CartesianImpedance, CartesianPosition, PenAxis, Posture], Field(discriminator="task")]


class LimitScale(_Spec):
    """Fractions of the catalog limits the controller may use (a safety margin)."""

    torque: float = Field(1.0, gt=0, le=1)
    velocity: float = Field(1.0, gt=0, le=1)
    acceleration: float = Field(1.0, gt=0, le=1)


class LimitDampers(_Spec):
    """How a joint comes to its limits, the hard ones kept below: within `influence` of a
    position limit it may approach at most at `gain` · room / `influence` (the velocity
    damper of the self-collision rows, on one joint: it slows on the way in and settles, where
    the braking bound alone would brake at full deceleration at the last moment); and it
    speeds up to its velocity limit over `velocity_time`, not within one period."""

    influence: float = Field(0.1, gt=0, description="rad: a joint nearer a position limit than this is slowed")
    gain: float = Field(0.5, gt=0, description="rad/s: the approach speed allowed at the influence distance")
    velocity_time: float = Field(0.02, gt=0, description="s: a joint comes to its velocity limit over this time")


class SelfCollision(_Spec):
    """The velocity damper that keeps the robot's links apart (Faverjon and Tournassoud): a
    pair of links closer than `influence` may approach at most at `gain` · (d − safety) /
    (influence − safety), so it stops at `safety`. Pairs with one joint between them (that
    joint's range is theirs), or closer than `safety` where the controller is bound (parts
    that touch by design), are left out."""

    influence: float = Field(0.05, gt=0, description="m: pairs nearer than this are constrained")
    safety: float = Field(0.01, ge=0, description="m: the distance a pair stops at")
    gain: float = Field(0.1, gt=0, description="m/s: the approach speed allowed at the influence distance")
    braking: float = Field(5.0, gt=0, description="m/s²: the largest separating acceleration a step asks for, "
                                                  "and the one a fast pair is watched early enough to brake at")

    @model_validator(mode="after")
    def _distances(self) -> "SelfCollision":
        if not self.safety < self.influence:
            raise ValueError(f"safety ({self.safety} m) must be below influence ({self.influence} m)")
        return self


Constraint = Literal["joint_position", "joint_velocity", "joint_acceleration", "joint_torque", "self_collision"]


class StackSpec(_Spec):
    """A stack of tasks: levels by priority, constraints, limit scales, tolerances."""

    levels: tuple[tuple[Task, ...], ...] = Field(min_length=1, description="highest priority first")
    constraints: tuple[Constraint, ...] = (
        "joint_position", "joint_velocity", "joint_acceleration", "joint_torque", "self_collision",
    )
    limits: LimitScale = LimitScale()
    limit_dampers: LimitDampers = LimitDampers()
    self_collision: SelfCollision = SelfCollision()
    priority_tolerance: float = Field(1e-6, gt=0, description="band kept around a higher level's optimum")
    fallback_damping: float = Field(10.0, gt=0, description="1/s: fallback joint damping is this times the joint inertia")


PAPER_STACK = StackSpec(
    levels=(
        (CartesianImpedance(task="cartesian_impedance"),),
        (Posture(task="posture"),),
    )
)


def load_stack(path: Path | str) -> StackSpec:
    """A stack spec file; errors name the file and the field."""
    return validate(StackSpec, read_document(path, ControlError), str(path), ControlError)
