"""The stack spec: ordered priority levels of tasks, plus constraints (a YAML file).

Nothing in a spec names a robot's links or sizes: tasks refer to semantic frames
(``ee_A``, or ``ee_*`` for every chain tip), so one spec fits every robot built.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, field_validator

from ..documents import read_document, validate
from ..errors import PlugworkError


class ControlError(PlugworkError):
    """A stack spec that does not validate, or does not fit the robot it is bound to."""


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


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

    @field_validator("stiffness")
    @classmethod
    def _stiffness(cls, v):
        if any(k < 0 for k in v) or not any(v):
            raise ValueError("stiffness values must be >= 0 and at least one > 0")
        return v


class Posture(_Spec):
    """Pulls towards the home state, or towards the measured joints after a reshape while
    running (so a reshape causes no torque jump); `Controller.set_posture` moves it."""

    task: Literal["posture"]
    stiffness: float = Field(30.0, gt=0, description="N m/rad on every joint")
    damping_ratio: float = Field(0.7, gt=0)


Task = Annotated[Union[CartesianImpedance, Posture], Field(discriminator="task")]


class LimitScale(_Spec):
    """Fractions of the catalog limits the controller may use (a safety margin)."""

    torque: float = Field(1.0, gt=0, le=1)
    velocity: float = Field(1.0, gt=0, le=1)
    acceleration: float = Field(1.0, gt=0, le=1)


class StackSpec(_Spec):
    """A stack of tasks: levels by priority, constraints, limit scales, tolerances."""

    levels: tuple[tuple[Task, ...], ...] = Field(min_length=1, description="highest priority first")
    constraints: tuple[Literal["joint_position", "joint_velocity", "joint_acceleration", "joint_torque"], ...] = (
        "joint_position", "joint_velocity", "joint_acceleration", "joint_torque",
    )
    limits: LimitScale = LimitScale()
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
