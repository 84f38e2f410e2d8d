"""Self-collision avoidance bound to one robot: each step, a row d̈ = J_d M⁻¹ δτ ≥ bound per
pair of links near each other (the stack spec's `SelfCollision`).

The damper asks ḋ ≥ −ξ (d − d_s) / (d_i − d_s) of the next period's distance rate, and no
faster an approach than braking can stop at d_s; with ḋ' = ḋ + dt·d̈ that is a bound on d̈,
capped by what the joints can give so that a pair already approaching fast is slowed as
hard as that, not asked the impossible (which would make the QP infeasible). J̇_d q̇ is left
out: times one period it is a fraction of a mm/s, and the next step measures ḋ again.

The step stays cheap because most pairs are far, and stay far for a while: each pair keeps a
lower bound of its distance (what coal last measured, less what the joints' motion since
could have taken off it), and coal (through Pinocchio) measures again only the pairs whose
bound has come within their watch distance.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin
from numba import njit

from ..model.geometry import bounding_radius
from ..model.robot import RobotModel
from .stack import SelfCollision

#: m: coal's default (1e-6) leaves a flat face's witness point loose by more than that
GJK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Nearest:
    """The closest constrained pair of the last step."""

    link1: str
    link2: str
    distance: float  # m


class CollisionAvoidance:
    """The pairs the model watches (model.geometry.CollisionShapes), less those closer than
    `safety` where the controller is bound (parts that touch there are left as they are)."""

    def __init__(self, robot: RobotModel, spec: SelfCollision, q: np.ndarray, period: float,
                 acceleration: np.ndarray) -> None:
        """`acceleration`: the joints' acceleration bounds (rad/s², by velocity; inf: none)."""
        model = robot.dynamics.model
        shapes = robot.collision_shapes
        self.spec = spec
        self.geometry = geometry = shapes.geometry.copy()
        self.gdata = pin.GeometryData(geometry)
        pin.computeDistances(model, robot.dynamics.data, geometry, self.gdata, np.asarray(q, float))
        at_q = np.array([r.min_distance for r in self.gdata.distanceResults])
        touching = at_q <= spec.safety
        watched = ~touching
        pairs = [(p.first, p.second) for p, w in zip(geometry.collisionPairs, watched) if w]
        self.link = shapes.link
        self.left_out = sorted({tuple(sorted((self.link[p.first], self.link[p.second])))
                                for p, t in zip(geometry.collisionPairs, touching) if t})
        geometry.removeAllCollisionPairs()  # (the pairs it held are references into it: copied above)
        for a, b in pairs:
            geometry.addCollisionPair(pin.CollisionPair(a, b))
        self.gdata = pin.GeometryData(geometry)
        with warnings.catch_warnings():  # coal 3 deprecates the flag, but Pinocchio's GeometryData sets it
            warnings.simplefilter("ignore", DeprecationWarning)
            for request in self.gdata.distanceRequests:
                # GJK from the last call's answer (Pinocchio's default) gives witness points that
                # differ by mm between two calls on one state, and rows that chatter with them
                request.enable_cached_gjk_guess = False
                request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
                request.gjk_tolerance = GJK_TOLERANCE
        objects = geometry.geometryObjects
        joint_of = np.array([g.parentJoint for g in objects], int)
        self.first = np.array([a for a, _ in pairs], int)
        self.second = np.array([b for _, b in pairs], int)
        centre = np.array([g.placement.translation for g in objects]).reshape(-1, 3)
        radius = np.array([bounding_radius(g.geometry) for g in objects])
        # which velocities move each shape: the columns of the world Jacobian that support its joint
        self.support = np.zeros((len(objects), model.nv))
        for k, j in enumerate(joint_of):
            for a in model.supports[int(j)][1:]:  # the universe moves nothing
                self.support[k, model.joints[a].idx_v] = 1.0
        self.lever = _levers(model, joint_of, centre, radius, self.first, self.second)
        self.known = at_q[watched]  # a lower bound of each pair's distance (see pairs_due)
        self.period = period
        self._reach = self.lever @ np.asarray(acceleration, float)  # the most |d̈| any allowed q̈ gives
        self._q = np.asarray(q, float).copy()
        self.nearest: Nearest | None = None
        self._empty = np.zeros((0, model.nv)), np.zeros(0)
        self._found = np.empty((self.pairs, 11))

    @property
    def pairs(self) -> int:
        """How many pairs of shapes are watched."""
        return len(self.first)

    def rows(self, model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J_d, d) of the pairs within each one's watch distance, from the kinematics `data`
        holds (computeAllTerms made them: placements and data.J). The step bounds J_d M⁻¹ δτ
        by `damper_bounds`."""
        self.nearest = None
        if not self.pairs:
            return self._empty
        spec = self.spec
        due, watch, fast = pairs_due(self.known, self.lever, q - self._q, v, spec.influence, spec.braking)
        damper = (spec.influence, spec.safety, spec.gain, spec.braking)
        self._q[:] = q
        if not len(due):
            return self._empty
        pin.updateGeometryPlacements(model, data, self.geometry, self.gdata)
        found, m, known = self._found, 0, self.known  # rows of (d, pair, normal, point 1, point 2)
        for k, w, u in zip(due.tolist(), watch.tolist(), fast.tolist()):
            r = pin.computeDistance(self.geometry, self.gdata, k)
            d = known[k] = r.min_distance
            # a row that no q̈ within the joints' accelerations could meet is left out: it
            # cannot act (|∂d/∂q_j| ≤ lever) and its witness points cost more than coal's call
            if d < w and allowed_rate(d, *damper) + u >= -self.period * self._reach[k]:
                found[m, 0], found[m, 1] = d, k
                found[m, 2:] = np.concatenate((r.normal, r.getNearestPoint1(), r.getNearestPoint2()))
                m += 1
        if not m:
            return self._empty
        found = found[:m]
        Jd = damper_rows(found, data.J, self.support, self.first, self.second)
        i = int(np.argmin(found[:, 0]))
        k = int(found[i, 1])
        self.nearest = Nearest(self.link[self.first[k]], self.link[self.second[k]], float(found[i, 0]))
        return Jd, found[:, 0].copy()


@njit(cache=True)
def pairs_due(known, lever, dq, v, influence, braking):
    """The pairs whose distance may now be within their watch distance, that distance, and
    how fast each may be approaching.

    `known[k]` is a lower bound of pair k's distance: what coal last measured, less what the
    joints' motion since could have taken off it (Σ |Δq_j| lever[k, j]; updated here). The
    watch distance is the influence distance, and beyond it the room a pair approaching fast
    needs to brake at `braking` (it approaches no faster than Σ |q̇_j| lever[k, j])."""
    pairs = known.shape[0]
    out, watch, speed = np.empty(pairs, np.int64), np.empty(pairs), np.empty(pairs)
    m = 0
    for k in range(pairs):
        moved, fast = 0.0, 0.0
        for j in range(dq.shape[0]):
            moved += abs(dq[j]) * lever[k, j]
            fast += abs(v[j]) * lever[k, j]
        known[k] -= moved
        w = influence + fast * fast / (2.0 * braking)
        if known[k] < w:
            out[m], watch[m], speed[m] = k, w, fast
            m += 1
    return out[:m], watch[:m], speed[:m]


@njit(cache=True)
def damper_rows(found, J, support, first, second):
    """J_d per row of `found` (d, pair, normal, point 1, point 2): ḋ = J_d q̇. A point's velocity
    is J_lin q̇ + (J_ang q̇) × p in world axes (data.J), so nᵀ of it is (nᵀ J_lin + (p × n)ᵀ J_ang) q̇,
    over the velocities that move the point's shape."""
    rows, nv = found.shape[0], J.shape[1]
    Jd = np.zeros((rows, nv))
    for r in range(rows):
        k, n = int(found[r, 1]), found[r, 2:5]
        for shape, p, sign in ((second[k], found[r, 8:11], 1.0), (first[k], found[r, 5:8], -1.0)):
            c = np.cross(p, n)
            for j in range(nv):
                if support[shape, j]:
                    Jd[r, j] += sign * (n[0] * J[0, j] + n[1] * J[1, j] + n[2] * J[2, j]
                                        + c[0] * J[3, j] + c[1] * J[4, j] + c[2] * J[5, j])
    return Jd


@njit(cache=True)
def allowed_rate(d, influence, safety, gain, braking):
    """The least ḋ the damper allows at distance d: −gain·(d − d_s)/(d_i − d_s), and no faster
    an approach than braking at `braking` stops at d_s; above 0 (parting) within d_s."""
    room = d - safety
    allowed = -gain * room / (influence - safety)
    if room > 0:
        allowed = max(allowed, -np.sqrt(2.0 * braking * room))
    return allowed


@njit(cache=True)
def damper_bounds(Jd, d, v, qdd_lower, qdd_upper, dt, influence, safety, gain, braking):
    """The bound of each row J_d q̈ ≥ bound: the next period's ḋ at least `allowed_rate`
    braking at `reach`, and the bound never above `reach`: half the d̈ that the joints'
    acceleration bounds allow, at most `braking` (a pair only a joint at its limit could part
    is asked what the others give, not what makes the QP infeasible)."""
    out = np.empty(Jd.shape[0])
    for r in range(Jd.shape[0]):
        reach = 0.0
        for i in range(Jd.shape[1]):
            reach += max(Jd[r, i] * qdd_lower[i], Jd[r, i] * qdd_upper[i])
        reach = max(min(0.5 * reach, braking), 1e-3)
        out[r] = min((allowed_rate(d[r], influence, safety, gain, reach) - Jd[r] @ v) / dt, reach)
    return out


def _levers(model: pin.Model, joint_of: np.ndarray, centre: np.ndarray, radius: np.ndarray, first: np.ndarray,
            second: np.ndarray) -> np.ndarray:
    """lever[pair, velocity]: how fast (m/s per rad/s) that joint can bring the pair's shapes
    together. A joint between the two (on the path to one, not the other) turns that one's
    shape, whose points lie within the joints' offsets down to it, plus its own extent, of
    the axis; a joint above both moves them alike and changes no distance."""
    def reach(joint: int, shape: int) -> float:
        # distance bound from `joint`'s origin to any point of `shape`, through the offsets below it
        j, out = int(joint_of[shape]), float(np.linalg.norm(centre[shape]) + radius[shape])
        while j != joint:
            out += float(np.linalg.norm(model.jointPlacements[j].translation))
            j = model.parents[j]
        return out

    lever = np.zeros((len(first), model.nv))
    for k, (a, b) in enumerate(zip(first, second)):
        up_a, up_b = set(model.supports[int(joint_of[a])]), set(model.supports[int(joint_of[b])])
        for joint, shape in [(j, a) for j in up_a - up_b] + [(j, b) for j in up_b - up_a]:
            if joint:
                lever[k, model.joints[joint].idx_v] = reach(joint, shape)
    return lever
