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

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit

from ..model.geometry import configured
from ..model.robot import RobotModel
from .stack import SelfCollision

#: m/s²: the least deceleration a row's braking bound assumes (its joints' reach, see
#: damper_bounds, never taken below this)
REACH_FLOOR = 1e-3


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
        self.spec, self.link, self.period = spec, shapes.link, period
        self._damper = (spec.influence, spec.safety, spec.gain, REACH_FLOOR)  # for allowed_rate's upper bound
        gdata = shapes.gdata  # the model's one, as its Data is
        pin.computeDistances(model, robot.dynamics.data, shapes.geometry, gdata, np.asarray(q, float))
        at_q = np.array([r.min_distance for r in gdata.distanceResults])
        keep = at_q > spec.safety
        self.left_out = sorted({tuple(sorted((self.link[a], self.link[b])))
                                for a, b in zip(shapes.first[~keep], shapes.second[~keep])})
        self.first, self.second = shapes.first[keep], shapes.second[keep]
        if keep.all():
            self.geometry, self.gdata = shapes.geometry, gdata
        else:
            self.geometry = geometry = shapes.geometry.copy()
            geometry.removeAllCollisionPairs()
            for a, b in zip(self.first.tolist(), self.second.tolist()):
                geometry.addCollisionPair(pin.CollisionPair(a, b))
            self.gdata = configured(pin.GeometryData(geometry))
        self.support, self.lever = shapes.support, shapes.lever[keep]
        self.known = at_q[keep]  # a lower bound of each pair's distance (see pairs_due)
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
        self._q[:] = q
        if not len(due):
            return self._empty
        pin.updateGeometryPlacements(model, data, self.geometry, self.gdata)
        found, m, known = self._found, 0, self.known  # rows of (d, pair, normal, point 1, point 2)
        for k, w, u in zip(due.tolist(), watch.tolist(), fast.tolist()):
            r = pin.computeDistance(self.geometry, self.gdata, k)
            d = known[k] = r.min_distance
            # a row that no q̈ within the joints' accelerations could meet is left out: it
            # cannot act (|∂d/∂q_j| ≤ lever; the least braking allows the fastest approach, so
            # the bound is at most this) and its witness points cost more than coal's call
            if d < w and allowed_rate(d, *self._damper) + u >= -self.period * self._reach[k]:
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
        reach = max(min(0.5 * reach, braking), REACH_FLOOR)
        out[r] = min((allowed_rate(d[r], influence, safety, gain, reach) - Jd[r] @ v) / dt, reach)
    return out


@njit(cache=True)
def with_pairs(Minv, lower, upper, Jd, d, v, dt, damper):
    """The accelerations bounded after the torque box, q̈ = M⁻¹ δτ, with each near pair's
    d̈ = J_d M⁻¹ δτ ≥ its `damper_bounds` row below them (`damper` = influence, safety, gain,
    braking): the compiled step and `Controller.problem` build the same QP from it."""
    n = Minv.shape[0]
    bound = damper_bounds(Jd, d, v, lower[n:], upper[n:], dt, damper[0], damper[1], damper[2], damper[3])
    return (np.concatenate((Minv, Jd @ Minv)), np.concatenate((lower, bound)),
            np.concatenate((upper, np.full(Jd.shape[0], 1e30))))
