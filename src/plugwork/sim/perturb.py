"""Model error for honest simulations: the plant's bodies differ from the catalog's.

Each body's error is drawn from a generator seeded by (seed, unit serial, body), so a
module keeps the same error in every robot it is bolted into: plugging another module in
changes nothing of the others, as with real parts.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..model.bodies import BodyTree
from ..model.identified import combine
from .sensors import unit_rng


class ModelErrorSpec(BaseModel):
    """Relative error on mass, inertia and joint friction, absolute error on the CoM; uniform, seeded."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mass: float = Field(0.0, ge=0, lt=1, description="each body's mass scaled by 1 + U(-mass, mass)")
    com: float = Field(0.0, ge=0, description="each CoM coordinate shifted by U(-com, com) metres")
    inertia: float = Field(0.0, ge=0, lt=1, description="inertia tensor scaled by 1 + U(-inertia, inertia)")
    friction: float = Field(0.0, ge=0, lt=1, description="each joint's viscous and Coulomb friction scaled by 1 + U(-friction, friction)")
    seed: int = 0

    @property
    def is_zero(self) -> bool:
        """Whether the plant is the model."""
        return not (self.mass or self.com or self.inertia or self.friction)


class Payload(BaseModel):
    """A load held by the tool (a point mass), e.g. a tool of unknown mass picked up."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mass: float = Field(gt=0, le=100, description="kg")
    com: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="in the tool body's frame (m)")


def perturb(tree: BodyTree, spec: ModelErrorSpec) -> BodyTree:
    """Each body scaled on its own; tensors stay positive definite (scaling keeps the shape)."""
    if spec.is_zero:
        return tree
    bodies = []
    for b in tree.bodies:
        rng = unit_rng(spec.seed, b.serial, b.part or b.name)
        k_mass = 1 + rng.uniform(-spec.mass, spec.mass)
        k_inertia = k_mass * (1 + rng.uniform(-spec.inertia, spec.inertia))
        com = b.com + rng.uniform(-spec.com, spec.com, 3)
        bodies.append(dataclasses.replace(b, mass=b.mass * k_mass, com=com, inertia=b.inertia * k_inertia))
    edges = []
    for e in tree.edges:
        if e.joint is not None and spec.friction:
            rng = unit_rng(spec.seed, e.serial, "friction")
            f = e.joint.friction
            k = 1 + rng.uniform(-spec.friction, spec.friction, 2)
            friction = f.model_copy(update={"viscous": f.viscous * k[0], "coulomb": f.coulomb * k[1]})
            e = dataclasses.replace(e, joint=e.joint.model_copy(update={"friction": friction}))
        edges.append(e)
    return dataclasses.replace(tree, bodies=tuple(bodies), edges=tuple(edges))


def add_payload(tree: BodyTree, payload: Payload | None) -> BodyTree:
    """The tree with `payload` rigidly added to the tool body of the first chain that has one."""
    if payload is None:
        return tree
    tool = next((c.tool for c in tree.chains if c.tool), None)
    if tool is None:
        raise ValueError("a payload needs an end effector to hold it; this robot has none")
    bodies = tuple(combine(b, payload.mass, np.asarray(payload.com, float), np.zeros((3, 3))) if b.name == tool else b
                   for b in tree.bodies)
    return dataclasses.replace(tree, bodies=bodies)
