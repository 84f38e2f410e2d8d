"""The SRDF's collision matrix, as MoveIt's Setup Assistant makes it: pairs of links whose
collision checks a planner may skip, each with its reason.

- "Adjacent": joined by a joint (fixed or moving) in φ.
- "Default": in collision at the home pose.
- "Always": in collision at every sampled pose.
("In collision" for Default and Always is within the margin too: a pair that only touches
when the margin is counted is left enabled, which is the safe side.)
- "Never": within MARGIN of each other at no sampled pose (random joint positions within
  the limits, seeded: the same robot gives the same matrix).

Collision geometry is checked with coal through Pinocchio's geometry model, built from the
URDF, with a kinematic model and Data of its own. That lets it run on the runtime's writer
thread, beside the loop, once the robot has been re-shaped. Results are cached by configuration
(the URDF's bytes under a fixed name, the samples, the seed) in a folder, so a configuration seen before
gets its matrix at once.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Callable

import numpy as np

from ..documents import write_all
from ..errors import PlugworkError
from .bodies import BodyTree

SAMPLES = 10000  # as MoveIt's Setup Assistant
SEED = 0
#: above this many joints the matrix is left to adjacency: sampling needs a Data of its own,
#: which grows as DOF³
MAX_SAMPLED_DOF = 60
#: m: a pair is "Never" only if no sample brings it closer than this (sampling misses the
#: rare poses where it touches; the margin catches most of them as near misses)
MARGIN = 0.02
ENV_CACHE = "PLUGWORK_CACHE"
PACE_EVERY = 4  # samples between two calls of `pace` (~1 ms of work)

Pair = tuple[str, str, str]  # link1, link2, reason


def cache_folder() -> Path:
    """$PLUGWORK_CACHE, else ~/.cache/plugwork (XDG_CACHE_HOME respected)."""
    if os.environ.get(ENV_CACHE):
        return Path(os.environ[ENV_CACHE])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "plugwork"


def adjacent_pairs(tree: BodyTree) -> list[Pair]:
    """Links joined by an edge of φ, disabled as Adjacent."""
    return [(e.parent, e.child, "Adjacent") for e in tree.edges]


def collision_matrix(tree: BodyTree, home: np.ndarray, *, samples: int = SAMPLES, seed: int = SEED,
                     cache: Path | None = None, pace: Callable[[], None] | None = None) -> list[Pair]:
    """Every disabled pair of links, adjacent ones first, then by name. `pace` is called
    between every few samples (a worker beside a control loop waits there for the loop's
    quiet moment, as for the model build)."""
    adjacent = adjacent_pairs(tree)
    if len(tree.actuated) > MAX_SAMPLED_DOF or samples <= 0:
        return adjacent
    from .urdf import write_urdf

    urdf = write_urdf(tree, "collisions")  # the robot's name is no part of the configuration
    key = hashlib.sha256(f"{samples}:{seed}:".encode() + urdf.encode()).hexdigest()
    folder = cache_folder() if cache is None else Path(cache)
    path = folder / "collisions" / f"{key}.json"
    try:
        return [tuple(p) for p in json.loads(path.read_text())]
    except (OSError, ValueError):
        pass
    pairs = adjacent + _sampled(urdf, home, samples, seed, {frozenset(p[:2]) for p in adjacent}, pace)
    try:  # a cache that cannot be written costs the next run a sampling, nothing else
        write_all(path.parent, {path.name: json.dumps(pairs)})
    except PlugworkError:
        pass
    return pairs


def _sampled(urdf: str, home: np.ndarray, samples: int, seed: int, skip: set, pace=None) -> list[Pair]:
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf)
    geometry = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.COLLISION)
    link = [model.frames[g.parentFrame].name for g in geometry.geometryObjects]
    for i in range(geometry.ngeoms):  # every pair, those on one rigid body too (they are Always or Never)
        for j in range(i + 1, geometry.ngeoms):
            if link[i] != link[j] and frozenset((link[i], link[j])) not in skip:
                geometry.addCollisionPair(pin.CollisionPair(i, j))
    data, gdata = model.createData(), pin.GeometryData(geometry)
    for request in gdata.collisionRequests:  # a pair that comes this close at a sample is not "Never"
        request.security_margin = MARGIN
    names = sorted({tuple(sorted((link[p.first], link[p.second]))) for p in geometry.collisionPairs})
    index = {n: k for k, n in enumerate(names)}
    of_pair = np.array([index[tuple(sorted((link[p.first], link[p.second])))] for p in geometry.collisionPairs], int)
    results = gdata.collisionResults

    def colliding(q) -> np.ndarray:
        """Per pair of links: in collision at q (any of their geometries)."""
        pin.computeCollisions(model, data, geometry, gdata, q, False)
        hits = np.fromiter((r.isCollision() for r in results), bool, len(of_pair))
        return np.bincount(of_pair[hits], minlength=len(names)) > 0

    at_home = colliding(np.asarray(home, float))
    rng = np.random.default_rng(seed)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    count = np.zeros(len(names), int)
    for k in range(samples):
        if pace is not None and k % PACE_EVERY == 0:
            pace()
        count += colliding(rng.uniform(lower, upper))
    out: list[Pair] = []
    for k, (a, b) in enumerate(names):
        reason = "Default" if at_home[k] else "Always" if count[k] == samples else "Never" if count[k] == 0 else None
        if reason:
            out.append((a, b, reason))
    return out
