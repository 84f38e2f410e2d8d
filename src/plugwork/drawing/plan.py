"""A drawing as a time-parameterised Cartesian trajectory, and its reachability check.

Every piece is a minimum-jerk profile (straight moves, pen down/up, and each stroke along
its arc length, split at sharp corners) whose peak speed and acceleration stay within the
given limits, centripetal acceleration included. The whole drawing is sampled at the
control rate, so the controller gets position, velocity and acceleration every cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import PlugworkError
from ..model.ik import AxisIk
from ..spatial import swing
from ..model.robot import RobotModel
from .sheet import Sheet
from .shapes import Strokes

CORNER = np.radians(25)  # strokes stop at corners sharper than this
SMOOTHING = 0.02  # s, window of the acceleration feed-forward
#: the pen may lean this far from the sheet's normal: a sheet taught by hand is tilted by a
#: few degrees, and an arm of pitch joints cannot lean its pen sideways
AXIS_TOLERANCE = np.radians(5.0)


class Unreachable(PlugworkError):
    """The current robot cannot follow the drawing; nothing moved."""


@dataclass
class Timeline:
    """A drawing's trajectory at the control rate: positions, velocities, accelerations, rotations."""

    dt: float
    position: np.ndarray  # N x 3, base frame
    velocity: np.ndarray
    acceleration: np.ndarray
    rotation: np.ndarray  # N x 3 x 3
    angular_velocity: np.ndarray  # N x 3, base axes
    angular_acceleration: np.ndarray
    pen_down: np.ndarray  # N, bool

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last."""
        return len(self.position) * self.dt


def _profile(duration: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk s(t), ṡ, s̈ from 0 to 1, sampled after t = 0 up to and including T."""
    n = max(1, int(np.ceil(duration / dt)))
    T = n * dt
    s = np.arange(1, n + 1) / n
    return 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / T, (60 * s - 180 * s**2 + 120 * s**3) / T**2


def _duration(length: float, speed: float, accel: float) -> float:
    # peaks of a minimum-jerk profile over a distance d in time T: 1.875 d/T and 5.774 d/T²
    return max(1.875 * length / speed, np.sqrt(5.774 * length / accel), 0.05)


def _line(a, b, speed, accel, dt) -> np.ndarray:
    s, _, _ = _profile(_duration(float(np.linalg.norm(b - a)), speed, accel), dt)
    return a + s[:, None] * (b - a)


def _pieces(poly: np.ndarray) -> list[np.ndarray]:
    """Split a polyline at sharp corners (the pen stops there)."""
    d = np.diff(poly, axis=0)
    keep = np.linalg.norm(d, axis=1) > 1e-9
    poly = np.vstack((poly[:1], poly[1:][keep]))
    d = np.diff(poly, axis=0)
    if len(d) < 2:
        return [poly]
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    turn = np.arccos(np.clip(np.sum(u[:-1] * u[1:], axis=1), -1, 1))
    cuts = np.flatnonzero(turn > CORNER) + 1
    return [poly[a : b + 1] for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(poly) - 1])]


def _along(poly: np.ndarray, speed: float, accel: float, dt: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    length = float(s[-1])
    if len(seg) > 1:  # radius of the tightest turn limits the speed: v² / r <= accel
        u = np.diff(poly, axis=0) / seg[:, None]
        turn = np.arccos(np.clip(np.sum(u[:-1] * u[1:], axis=1), -1, 1))
        r = np.min(0.5 * (seg[:-1] + seg[1:]) / np.maximum(turn, 1e-9))
        speed = min(speed, np.sqrt(accel * r))
    prof, _, _ = _profile(_duration(length, speed, accel), dt)
    at = prof * length
    return np.column_stack([np.interp(at, s, poly[:, i]) for i in range(3)])


def plan_drawing(
    sheet: Sheet, strokes: Strokes, start: np.ndarray, dt: float, *,
    draw_speed: float = 0.08, travel_speed: float = 0.2, accel: float = 0.8, lift: float = 0.02,
    turn_speed: float = 1.0,
) -> Timeline:
    """From the pose `start` (4x4): turn the pen normal to the sheet on the way down to its
    height, travel above the first stroke, then for each stroke pen down, draw, pen up, and
    travel to the next."""
    pos: list[np.ndarray] = []
    down: list[np.ndarray] = []

    def add(points: np.ndarray, pen: bool) -> None:
        pos.append(points)
        down.append(np.full(len(points), pen))

    # approach: turn the pen normal to the sheet while going to the sheet's height above
    # where the tip is now (a tilt in the arm's own vertical plane, which even a 4-DOF arm
    # can do), then travel with the pen so: its twist about its axis is free
    R0 = start[:3, :3]
    R1 = swing(R0[:, 2], -sheet.z) @ R0
    w = pin.log3(R0.T @ R1)
    angle = float(np.linalg.norm(w))
    p0 = start[:3, 3]
    p1 = p0 - ((p0 - sheet.origin) @ sheet.z - lift) * sheet.z
    T = max(_duration(float(np.linalg.norm(p1 - p0)), travel_speed, accel), 1.875 * angle / turn_speed)
    s, sd, sdd = _profile(T, dt)
    n_turn = len(s)
    add(p0 + s[:, None] * (p1 - p0), False)
    here = p1
    for k, stroke in enumerate(strokes):
        top = sheet.to_base(stroke[:1], lift)[0]
        if np.linalg.norm(top - here) > 1e-9:
            add(_line(here, top, travel_speed, accel, dt), False)
        on = sheet.to_base(stroke[:1])[0]
        add(_line(top, on, travel_speed, accel, dt), False)
        for piece in _pieces(sheet.to_base(stroke)):
            add(_along(piece, draw_speed, accel, dt), True)
        end = sheet.to_base(stroke[-1:])[0]
        here = end + lift * sheet.z
        add(_line(end, here, travel_speed, accel, dt), False)
    P = np.vstack(pos)
    V = np.gradient(P, dt, axis=0)
    # a polyline turns at its vertices: spread those impulses over SMOOTHING seconds, which
    # leaves the mean (centripetal) acceleration of a sampled curve
    width = max(1, int(round(SMOOTHING / dt)) | 1)
    kernel = np.ones(width) / width
    A = np.column_stack([np.convolve(c, kernel, mode="same") for c in np.gradient(V, dt, axis=0).T])
    n = len(P)
    R = np.repeat(R1[None], n, axis=0)
    Wv = np.zeros((n, 3))
    Wa = np.zeros((n, 3))
    if angle > 1e-9:
        axis_world = R0 @ (w / angle)
        for i in range(n_turn):
            R[i] = R0 @ pin.exp3(w * s[i])
        Wv[:n_turn] = axis_world * (angle * sd)[:, None]
        Wa[:n_turn] = axis_world * (angle * sdd)[:, None]
    return Timeline(dt, P, V, A, R, Wv, Wa, np.concatenate(down))


def check_reach(robot: RobotModel, frame: str, timeline: Timeline, q0: np.ndarray, sheet: Sheet | None = None,
                every: float = 0.01) -> list[np.ndarray]:
    """IK along the whole trajectory (position and pen axis, twist free), warm-started from
    q0; raises Unreachable naming the first point the robot cannot reach."""
    ik = AxisIk(robot, frame)
    step = max(1, int(round(every / timeline.dt)))
    idx = np.unique(np.r_[np.arange(0, len(timeline.position), step), len(timeline.position) - 1])
    q = np.array(q0, dtype=float)
    solutions = []
    for i in idx:
        res = ik.solve(q, timeline.position[i], timeline.rotation[i][:, 2], iterations=100 if solutions else 300,
                       axis_tol=AXIS_TOLERANCE)
        if not res.ok:  # a warm start can sit in a branch that does not get there: a second try from home
            res = ik.solve(robot.q_home, timeline.position[i], timeline.rotation[i][:, 2], iterations=300,
                           axis_tol=AXIS_TOLERANCE)
        if not res.ok:
            p = timeline.position[i]
            where = f"base frame ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m"
            if sheet is not None:
                u, v = sheet.to_sheet(p)[0]
                where = f"sheet point ({u * 1e3:.0f}, {v * 1e3:.0f}) mm, " + where
            raise Unreachable(
                f"the {robot.dof}-DOF robot cannot reach {where} at t = {i * timeline.dt:.2f} s of the drawing "
                f"(closest: {res.position_error * 1e3:.0f} mm away, pen axis off by {np.degrees(res.axis_error):.0f} deg)"
            )
        q = res.q
        solutions.append(q)
    return solutions
