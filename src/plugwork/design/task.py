"""The design task: what the robot must do, before any module is chosen.

Points and regions are TCP positions in the task's frame (``frame: world``, where the base
sits at `base`) or in the base module's own frame (``frame: base``). A region is a
rectangle (a sheet) sampled as a grid, its corners included. Everything is checked when
the file is read, and an error names the file and the field.
"""

from __future__ import annotations

import math
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..documents import read_document, validate
from ..errors import TaskError
from ..spatial import Transform, transform

OBJECTIVES = ("modules", "mass", "cost", "torque_margin")
Vec3 = tuple[float, float, float]
#: m: a task point this far from the base is beyond any assembly plugwork would propose
MAX_DISTANCE = 20.0


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _direction(v: Vec3 | None) -> Vec3 | None:
    if v is not None and math.hypot(*v) < 1e-9:
        raise ValueError("a tool axis must be a non-zero direction")
    return v


def _within(v: Vec3) -> Vec3:
    if math.hypot(*v) > MAX_DISTANCE:
        raise ValueError(f"{list(v)} is more than {MAX_DISTANCE} m from the origin")
    return v


class Placement(_Strict):
    """Where the base module sits in the task's frame."""

    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)

    _xyz = field_validator("xyz")(lambda v: _within(v))

    @field_validator("rpy")
    @classmethod
    def _angles(cls, v: Vec3) -> Vec3:
        if any(abs(a) > 4 * math.pi for a in v):
            raise ValueError(f"rpy {list(v)} is not in radians (|angle| > 4π)")
        return v


class Point(_Strict):
    """A TCP position; with `axis`, the direction the tool's Z must point (twist free)."""

    xyz: Vec3
    axis: Vec3 | None = None

    _xyz = field_validator("xyz")(lambda v: _within(v))
    _axis = field_validator("axis")(lambda v: _direction(v))


class Region(_Strict):
    """A rectangle from `origin` along the edges `x` and `y`, sampled with about `samples` points."""

    origin: Vec3
    x: Vec3
    y: Vec3
    axis: Vec3 | None = None
    samples: int = Field(25, ge=1, le=400)

    _origin = field_validator("origin")(lambda v: _within(v))
    _axis = field_validator("axis")(lambda v: _direction(v))

    @model_validator(mode="after")
    def _edges(self) -> "Region":
        x, y = np.array(self.x), np.array(self.y)
        if np.linalg.norm(x) < 1e-4 or np.linalg.norm(y) < 1e-4:
            raise ValueError("both edges x and y must be longer than 0.1 mm")
        if np.linalg.norm(np.cross(x, y)) < 1e-3 * np.linalg.norm(x) * np.linalg.norm(y):
            raise ValueError(f"edges x {list(self.x)} and y {list(self.y)} are parallel: they span no rectangle")
        return self

    def points(self) -> list[Point]:
        """A grid of nx × ny ≥ samples points over the rectangle, corners included."""
        lx, ly = np.linalg.norm(self.x), np.linalg.norm(self.y)
        nx = 1 if self.samples == 1 else max(2, round(math.sqrt(self.samples * lx / ly)))
        ny = 1 if self.samples == 1 else max(2, math.ceil(self.samples / nx))
        o, x, y = np.array(self.origin), np.array(self.x), np.array(self.y)
        us = [0.5] if nx == 1 else np.linspace(0.0, 1.0, nx)
        vs = [0.5] if ny == 1 else np.linspace(0.0, 1.0, ny)
        return [Point(xyz=tuple(float(c) for c in o + u * x + v * y), axis=self.axis) for u in us for v in vs]


class Obstacle(_Strict):
    """A box the robot must not touch at any solution (sizes in m, placed in the task's frame)."""

    box: tuple[float, float, float]
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)

    @field_validator("box")
    @classmethod
    def _size(cls, v):
        if any(not 0 < s <= MAX_DISTANCE for s in v):
            raise ValueError(f"box sizes must be in (0, {MAX_DISTANCE}] m, got {list(v)}")
        return v


class Branch(_Strict):
    """One branch of a tree robot: its own tool, payload and points (each on its own base connector)."""

    tool: str = Field("any", description="catalog end effector, or any")
    payload_kg: float = Field(0.0, ge=0, le=1e3)
    points: tuple[Point, ...] = ()
    regions: tuple[Region, ...] = ()

    @model_validator(mode="after")
    def _has_points(self) -> "Branch":
        if not self.points and not self.regions:
            raise ValueError("a branch needs `points` or `regions`")
        return self


class DesignLimits(_Strict):
    """What an assembly may be: modules counted with the base and the tool."""

    max_modules: int = Field(12, ge=2, le=30)
    max_mass_kg: float = Field(40.0, gt=0, le=1e4)
    torque_margin: float = Field(0.8, gt=0, le=1.0, description="static torque at most this fraction of each effort limit")


class Task(_Strict):
    """What the robot must do: see the module docstring and examples/tasks/."""

    base: Placement = Placement()
    frame: Literal["world", "base"] = Field("world", description="the frame of points, regions and obstacles")
    base_module: str | None = Field(None, description="the catalog base to use; default every base of the pool")
    tool: str = Field("any", description="catalog end effector, or any")
    payload_kg: float = Field(0.0, ge=0, le=1e3)
    points: tuple[Point, ...] = ()
    regions: tuple[Region, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    limits: DesignLimits = DesignLimits()
    objective: Literal["modules", "mass", "cost", "torque_margin"] = "modules"
    modules: tuple[str, ...] | None = Field(None, description="the modules the search may use; default the whole catalog")
    costs: dict[str, float] = Field(default_factory=dict, description="price per module, for objective cost")
    mount_angles_deg: tuple[float, ...] = Field((0.0, 90.0, 180.0, 270.0), min_length=1, max_length=24)
    seed: int = Field(0, ge=0, le=2**32 - 1, description="seeds the IK's random restarts: same seed, same result")
    branches: tuple[Branch, ...] = Field((), max_length=3, description="a tree: one chain per branch, each on its "
                                         "own base connector, instead of tool, payload_kg, points and regions")

    @model_validator(mode="after")
    def _sensible(self) -> "Task":
        if self.branches:
            if self.points or self.regions or self.tool != "any" or self.payload_kg:
                raise ValueError("with `branches`, give tool, payload_kg, points and regions in each branch")
            if len(self.branches) < 2:
                raise ValueError("branches: a tree has two branches or more; one is a serial chain (use points)")
        elif not self.points and not self.regions:
            raise ValueError("the task has no points: give `points` or `regions`")
        if any(not -360 <= a < 360 for a in self.mount_angles_deg):
            raise ValueError(f"mount_angles_deg must be in [-360, 360), got {list(self.mount_angles_deg)}")
        if any(c < 0 or not math.isfinite(c) for c in self.costs.values()):
            raise ValueError("costs must be finite and not negative")
        if self.frame == "base" and (any(self.base.xyz) or any(self.base.rpy)):
            raise ValueError("frame: base gives points in the base's own frame, so `base` must stay at the origin")
        return self

    def branch_tasks(self) -> list["Task"]:
        """Each branch as a serial task (the others need a joint and a tool at least)."""
        spare = 2 * (len(self.branches) - 1)
        limits = self.limits.model_copy(update={"max_modules": max(2, self.limits.max_modules - spare)})
        return [self.model_copy(update={"tool": b.tool, "payload_kg": b.payload_kg, "points": b.points,
                                        "regions": b.regions, "branches": (), "limits": limits})
                for b in self.branches]

    @cached_property
    def base_pose(self) -> Transform:
        """The base module's frame in the task's frame."""
        return transform(self.base.xyz, self.base.rpy)

    def targets(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every point in the base frame (a tree's branch after branch): positions (N×3),
        unit axes (N×3, zero when free), and whether each axis is constrained (N)."""
        pts = [p for b in (self.branches or (self,)) for p in (*b.points, *(q for r in b.regions for q in r.points()))]
        inv = np.linalg.inv(self.base_pose) if self.frame == "world" else np.eye(4)
        xyz = np.array([inv[:3, :3] @ p.xyz + inv[:3, 3] for p in pts])
        axes = np.array([inv[:3, :3] @ p.axis / np.linalg.norm(p.axis) if p.axis else np.zeros(3) for p in pts])
        return xyz, axes, np.array([p.axis is not None for p in pts])

    def obstacle_poses(self) -> list[np.ndarray]:
        """Each obstacle's box frame in the base frame."""
        inv = np.linalg.inv(self.base_pose) if self.frame == "world" else np.eye(4)
        return [inv @ transform(o.xyz, o.rpy) for o in self.obstacles]

    def gravity(self) -> np.ndarray:
        """Gravity (m/s²) in the base frame: the task's frame has Z up."""
        g = np.array([0.0, 0.0, -9.81])
        return g if self.frame == "base" else self.base_pose[:3, :3].T @ g


def parse_task(data: object, source: str = "task") -> Task:
    """A task from parsed YAML; errors name the field."""
    return validate(Task, data, source, TaskError)


def load_task(path: Path | str) -> Task:
    """A task file; errors name the file and the field."""
    return parse_task(read_document(path, TaskError), str(path))
