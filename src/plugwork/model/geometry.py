"""Body tree φ -> Pinocchio's collision geometry (coal shapes), built without the URDF.

Writing the URDF and parsing it back costs 7-20 ms for the examples, on every hot-plug.
Built here from the shapes the catalog gives, it takes about a millisecond and is what
`pin.buildGeomFromUrdfString` makes of the written file for boxes, cylinders and spheres
(tests/test_self_collision.py holds the distances equal). `collision_shapes` then picks the
pairs a controller must watch (in the rebuild, off the loop's thread). A mesh becomes its
axis-aligned bounding box in its own frame: larger than the mesh, so the safe side, and a
convex primitive, whose distance costs microseconds where a mesh's costs far more.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..catalog.schema import Shape
from ..spatial import transform
from .bodies import BodyTree

#: above this many pairs of shapes (a 100-module tree has 9000) the per-step pass over their
#: bounds and the first measurement of every pair cost milliseconds: none is watched, and the
#: controller says so
MAX_PAIRS = 2000
#: m: coal's default (1e-6) leaves a flat face's witness point loose by more than that
GJK_TOLERANCE = 1e-9
#: configurations sampled to find the pairs whose distance no motion changes
SAMPLES = 4
SEED = 0


@dataclass(frozen=True)
class CollisionShapes:
    """The robot's collision shapes, with the pairs whose distance a motion can change and
    that no joint's own range accounts for: shapes with at least two moving joints between
    them (two bodies that one joint connects are its module designer's business: the joint's
    limits say how far they fold, and the catalog's shapes are too coarse near a joint to
    say better), apart at home, and not at one distance in every configuration."""

    geometry: pin.GeometryModel  # its collision pairs are those pairs
    link: tuple[str, ...]  # the body of each shape
    first: np.ndarray  # per pair, its two shapes
    second: np.ndarray
    support: np.ndarray  # support[shape, velocity]: 1 where that joint moves the shape
    lever: np.ndarray  # lever[pair, velocity]: m/s per rad/s that joint can bring the pair together
    gdata: pin.GeometryData  # the model's one (as its Data), its requests `configured`
    #: pairs there were, when more than MAX_PAIRS: then none is kept (0: all are)
    too_many: int = 0


def collision_shapes(tree: BodyTree, model: pin.Model, data: pin.Data, home: np.ndarray) -> CollisionShapes:
    """`collision_model` and the pairs a controller must watch (see CollisionShapes). `data`:
    the model's Data (a Data grows as DOF³; the model keeps one)."""
    # the shapes in collision_model's order, by body, counted before any is built
    link = tuple(b.name for b in tree.bodies for _ in b.collision)
    joint = [model.frames[model.getFrameId(name)].parentJoint for name in link]
    above = np.zeros((model.njoints, model.njoints))  # above[j, a]: joint a moves joint j's body
    for j in range(1, model.njoints):
        above[j, list(model.supports[j])[1:]] = 1.0
    moved = above[joint].reshape(len(link), model.njoints)  # by shape
    between = moved @ (1 - moved).T + (1 - moved) @ moved.T  # joints moving one shape, not the other
    apart = np.triu(between >= 2, 1)
    if np.count_nonzero(apart) > MAX_PAIRS:
        none, nv, empty = np.zeros(0, int), model.nv, pin.GeometryModel()
        return CollisionShapes(empty, (), none, none, np.zeros((0, nv)), np.zeros((0, nv)), pin.GeometryData(empty),
                               int(np.count_nonzero(apart)))
    candidates = [(int(i), int(j)) for i, j in zip(*np.nonzero(apart))]
    geometry = collision_model(tree, model)
    objects = geometry.geometryObjects
    assert tuple(model.frames[g.parentFrame].name for g in objects) == link
    for i, j in candidates:
        geometry.addCollisionPair(pin.CollisionPair(i, j))
    gdata = pin.GeometryData(geometry)
    rng = np.random.default_rng(SEED)
    poses = [np.asarray(home, float)] + [rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
                                         for _ in range(SAMPLES)]
    results = gdata.distanceResults
    d = np.empty((len(poses), len(candidates)))
    for row, q in zip(d, poses):
        pin.computeDistances(model, data, geometry, gdata, q)
        row[:] = [r.min_distance for r in results]
    keep = [c for k, c in enumerate(candidates) if d[0, k] > 0 and np.ptp(d[:, k]) > 1e-9]
    geometry.removeAllCollisionPairs()
    for i, j in keep:
        geometry.addCollisionPair(pin.CollisionPair(i, j))
    first, second = (np.array([p[k] for p in keep], int).reshape(-1) for k in (0, 1))
    support = np.zeros((len(link), model.nv))  # the columns of the world Jacobian that move each shape
    support[:, [model.joints[a].idx_v for a in range(1, model.njoints)]] = moved[:, 1:]
    centre = np.array([g.placement.translation for g in objects]).reshape(-1, 3)
    radius = np.array([bounding_radius(g.geometry) for g in objects])
    lever = _levers(model, np.array(joint, int), centre, radius, support, first, second)
    return CollisionShapes(geometry, link, first, second, support, lever, configured(pin.GeometryData(geometry)))


def _levers(model: pin.Model, joint_of: np.ndarray, centre: np.ndarray, radius: np.ndarray, support: np.ndarray,
            first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """lever[pair, velocity]: how fast (m/s per rad/s) that joint can bring the pair's shapes
    together. A joint between the two (on the path to one, not the other) turns that one's
    shape, whose points lie within the joints' offsets down to it, plus its own extent, of
    the axis; a joint above both moves them alike and changes no distance."""
    down = np.zeros(model.njoints)  # Σ of the joints' offsets from the root down to each joint
    for j in range(1, model.njoints):
        down[j] = down[model.parents[j]] + np.linalg.norm(model.jointPlacements[j].translation)
    at_velocity = np.zeros(model.nv)
    for j in range(1, model.njoints):
        at_velocity[model.joints[j].idx_v] = down[j]
    extent = np.linalg.norm(centre, axis=1) + radius + down[joint_of]  # shape's reach from the root's joint

    def side(a, b):
        return support[a] * (1 - support[b]) * (extent[a][:, None] - at_velocity)

    return side(first, second) + side(second, first)


def configured(gdata: pin.GeometryData) -> pin.GeometryData:
    """GJK from a fixed start: from the last call's answer (Pinocchio's default) two calls on
    one state give witness points a millimetre apart, and rows that chatter with them."""
    with warnings.catch_warnings():  # coal 3 deprecates the flag, but Pinocchio's GeometryData sets it
        warnings.simplefilter("ignore", DeprecationWarning)
        for request in gdata.distanceRequests:
            request.enable_cached_gjk_guess = False
            request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
            request.gjk_tolerance = GJK_TOLERANCE
    return gdata


def collision_model(tree: BodyTree, model: pin.Model) -> pin.GeometryModel:
    """One geometry object per collision shape of every body, on the body's frame of `model`
    (the model `native.build_model` made of the same tree); named `<body>_<k>`, as the URDF
    parser names them."""
    geometry = pin.GeometryModel()
    for b in tree.bodies:
        if not b.collision:
            continue
        frame_id = model.getFrameId(b.name)
        frame = model.frames[frame_id]
        for k, g in enumerate(b.collision):
            shape, offset = _shape(g.shape)
            placement = frame.placement * pin.SE3(transform(g.origin.xyz, g.origin.rpy)) * offset
            obj = pin.GeometryObject(f"{b.name}_{k}", frame.parentJoint, frame_id, placement, shape)
            geometry.addGeometryObject(obj)
    return geometry


def bounding_radius(shape: coal.CollisionGeometry) -> float:
    """The radius of a sphere about the shape's own origin that holds it."""
    if isinstance(shape, coal.Box):
        return float(np.linalg.norm(shape.halfSide))
    if isinstance(shape, coal.Cylinder):
        return float(np.hypot(shape.radius, shape.halfLength))
    if isinstance(shape, coal.Sphere):
        return float(shape.radius)
    raise TypeError(f"no bounding radius for {type(shape).__name__}")


def _shape(s: Shape) -> tuple[coal.CollisionGeometry, pin.SE3]:
    """The coal shape and its centre's offset in the geometry's frame (a mesh's box is off its origin)."""
    if s.box is not None:
        return coal.Box(*s.box), pin.SE3.Identity()
    if s.cylinder is not None:
        return coal.Cylinder(*s.cylinder), pin.SE3.Identity()
    if s.sphere is not None:
        return coal.Sphere(s.sphere), pin.SE3.Identity()
    import trimesh

    lo, hi = trimesh.load(s.mesh, force="mesh").bounds * np.asarray(s.scale, float)
    return coal.Box(*np.maximum(hi - lo, 1e-6)), pin.SE3(np.eye(3), (lo + hi) / 2)
