"""Model error for honest simulations: the plant's bodies differ from the catalog's."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..model.bodies import BodyTree


class ModelErrorSpec(BaseModel):
    """Relative error on mass and inertia, absolute error on the CoM; uniform, seeded."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mass: float = Field(0.0, ge=0, lt=1, description="each body's mass scaled by 1 + U(-mass, mass)")
    com: float = Field(0.0, ge=0, description="each CoM coordinate shifted by U(-com, com) metres")
    inertia: float = Field(0.0, ge=0, lt=1, description="inertia tensor scaled by 1 + U(-inertia, inertia)")
    seed: int = 0

    @property
    def is_zero(self) -> bool:
        return not (self.mass or self.com or self.inertia)


def perturb(tree: BodyTree, spec: ModelErrorSpec) -> BodyTree:
    """Each body scaled on its own; tensors stay positive definite (scaling keeps the shape)."""
    if spec.is_zero:
        return tree
    rng = np.random.default_rng(spec.seed)
    bodies = []
    for b in tree.bodies:
        k_mass = 1 + rng.uniform(-spec.mass, spec.mass)
        k_inertia = k_mass * (1 + rng.uniform(-spec.inertia, spec.inertia))
        com = b.com + rng.uniform(-spec.com, spec.com, 3)
        bodies.append(dataclasses.replace(b, mass=b.mass * k_mass, com=com, inertia=b.inertia * k_inertia))
    return dataclasses.replace(tree, bodies=tuple(bodies))
