"""Identified unit parameters onto the body tree: each body and joint of a unit with a
record gets the record's values; everything else keeps the catalog's."""

from __future__ import annotations

import dataclasses
from typing import Mapping

import numpy as np

from ..catalog.schema import Friction
from ..catalog.units import UnitParameters
from .bodies import Body, BodyTree


def combine(body: Body, mass: float, com: np.ndarray, inertia: np.ndarray) -> Body:
    """`body` with a second rigid body (mass, CoM in the body frame, inertia about its CoM) added."""
    m = body.mass + mass
    c = (body.mass * body.com + mass * com) / m

    def shifted(i, mi, ci):
        d = ci - c
        return i + mi * (d @ d * np.eye(3) - np.outer(d, d))

    return dataclasses.replace(body, mass=m, com=c,
                               inertia=shifted(body.inertia, body.mass, body.com) + shifted(inertia, mass, com))


def apply_units(tree: BodyTree, units: Mapping[int, UnitParameters]) -> tuple[BodyTree, tuple[int, ...]]:
    """The tree with every record applied, and the serials whose records were used."""
    used: set[int] = set()
    bodies = []
    for b in tree.bodies:
        rec = units.get(b.serial)
        est = next((x for x in rec.bodies if x.part == b.part), None) if rec is not None else None
        if est is not None:
            b = dataclasses.replace(b, mass=est.mass, com=np.asarray(est.com, float), inertia=est.inertia.matrix())
            used.add(b.serial)
        if rec is not None and rec.payload is not None and any(c.tool == b.name for c in tree.chains):
            b = combine(b, rec.payload.mass, np.asarray(rec.payload.com, float), np.zeros((3, 3)))
            used.add(b.serial)
        bodies.append(b)
    edges = []
    for e in tree.edges:
        rec = units.get(e.serial)
        if e.joint is not None and rec is not None and rec.friction is not None:
            r = rec.friction
            f = Friction(viscous=r.viscous, coulomb=r.coulomb, offset=r.offset, stribeck=r.stribeck,
                         stribeck_velocity=r.stribeck_velocity or Friction().stribeck_velocity, load=r.load)
            e = dataclasses.replace(e, joint=e.joint.model_copy(update={"friction": f}))
            used.add(e.serial)
        edges.append(e)
    return dataclasses.replace(tree, bodies=tuple(bodies), edges=tuple(edges)), tuple(sorted(used))
