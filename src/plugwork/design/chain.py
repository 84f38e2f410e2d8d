"""A serial chain's kinematics and static torques, compiled: the inner loop of the design search.

A candidate is judged at every task point, by inverse kinematics and then by the torque
that holds it there against gravity and the payload. Through Pinocchio's Python API each
iteration of the IK costs tens of microseconds of call overhead, more than the maths; on
a serial chain of revolute or prismatic joints about their own Z the forward kinematics,
the Jacobian and the static torques are a few loops, here compiled with numba. The chain's
numbers come from the Pinocchio model discovery builds (`serial_chain`), and tests hold
them equal to Pinocchio's (`framesForwardKinematics`, `computeGeneralizedGravity`).

The IK is model.ik.AxisIk's: damped least squares on the position, the tool axis in the
position's null space, the twist about the tool's Z left free, the joints clipped within
their limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..errors import PlugworkError
from ..model.robot import RobotModel


@dataclass(frozen=True)
class SerialChain:
    """Joint i's placement in joint i-1's frame (joint 0: in the base frame), its kind
    (0 revolute, 1 prismatic), limits, and the rigid mass it carries; the TCP in the last joint."""

    placements: np.ndarray  # (n, 4, 4)
    kinds: np.ndarray  # (n,)
    lower: np.ndarray
    upper: np.ndarray
    effort: np.ndarray
    home: np.ndarray
    masses: np.ndarray  # (n + 1,): index 0 the base's, then each joint's rigid body
    levers: np.ndarray  # (n + 1, 3): centres of mass in their joint frames
    tcp: np.ndarray  # (4, 4)
    joints: np.ndarray  # (n,): where the chain's joints are in the robot's q

    @property
    def dof(self) -> int:
        """Joints of the chain."""
        return len(self.kinds)


def serial_chain(robot: RobotModel, frame: str) -> SerialChain:
    """The compiled kernels' view of a serial robot's model; refuses a tree (whose other
    branches would weigh on the chain's joints unseen)."""
    model = robot.dynamics.model
    if any(model.parents[i] != i - 1 for i in range(1, model.njoints)):
        raise PlugworkError(f"{robot.name}: not a serial chain, the design kernels take serial chains only")
    return path_chain(robot, frame)


def path_chain(robot: RobotModel, frame: str) -> SerialChain:
    """The joints from the base to `frame` as a serial chain (`joints`: their indices in q);
    its kinematics are exact on any tree, its static torques only on a serial robot."""
    model = robot.dynamics.model
    f = model.frames[model.getFrameId(frame)]
    path, j = [], f.parentJoint
    while j > 0:
        path.append(j)
        j = model.parents[j]
    path.reverse()
    kinds = []
    for i in path:
        short = model.joints[i].shortname()
        if short not in ("JointModelRZ", "JointModelPZ"):
            raise PlugworkError(f"{robot.name}: joint {model.names[i]} is a {short}, not a joint about its Z")
        kinds.append(0 if short == "JointModelRZ" else 1)
    n, q = len(path), np.array([model.joints[i].idx_q for i in path], np.int64)
    return SerialChain(
        placements=np.array([model.jointPlacements[i].homogeneous for i in path]).reshape(n, 4, 4),
        kinds=np.array(kinds, np.int64),
        lower=np.array(model.lowerPositionLimit, float)[q], upper=np.array(model.upperPositionLimit, float)[q],
        effort=np.array(model.effortLimit, float)[q], home=robot.q_home.astype(float)[q],
        masses=np.array([model.inertias[i].mass for i in (0, *path)]),
        levers=np.array([model.inertias[i].lever for i in (0, *path)]).reshape(n + 1, 3),
        tcp=np.array(f.placement.homogeneous), joints=q,
    )


@njit(cache=True)
def _joint(kind, q):
    T = np.eye(4)
    if kind == 0:
        c, s = np.cos(q), np.sin(q)
        T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    else:
        T[2, 3] = q
    return T


@njit(cache=True)
def forward(placements, kinds, tcp, q):
    """Every joint frame in the base frame (n, 4, 4) and the TCP's (4, 4)."""
    n = len(kinds)
    frames = np.empty((n, 4, 4))
    T = np.eye(4)
    for i in range(n):
        T = T @ placements[i] @ _joint(kinds[i], q[i])
        frames[i] = T
    return frames, T @ tcp


@njit(cache=True)
def _jacobian(frames, kinds, tip):
    n = len(kinds)
    J = np.zeros((6, n))
    for i in range(n):
        z = frames[i, :3, 2]
        if kinds[i] == 0:
            J[:3, i] = np.cross(z, tip - frames[i, :3, 3])
            J[3:, i] = z
        else:
            J[:3, i] = z
    return J


@njit(cache=True)
def _errors(T, target, axis, free_axis):
    z = T[:3, 2].copy()
    r_pos = target - T[:3, 3]
    if free_axis:
        return r_pos, np.zeros(3), 0.0
    r_ang = np.cross(z, axis)
    return r_pos, r_ang, np.arctan2(np.linalg.norm(r_ang), z @ axis)


@njit(cache=True)
def solve_ik(placements, kinds, tcp, lower, upper, q0, target, axis, free_axis, iterations, position_tol, axis_tol,
             damping):
    """q with the TCP at `target` and its Z along `axis` (unless `free_axis`): (q, position
    error, axis error, converged). Stops early once ten iterations gain less than 2 %: a
    start that is not converging is better given up for the next."""
    n = len(kinds)
    q = np.minimum(np.maximum(q0.copy(), lower), upper)
    eye3, eyen = np.eye(3), np.eye(n)
    before = np.inf
    for it in range(iterations):
        frames, T = forward(placements, kinds, tcp, q)
        r_pos, r_ang, ang = _errors(T, target, axis, free_axis)
        err = np.linalg.norm(r_pos)
        if err < position_tol and ang < axis_tol:
            return q, err, ang, True
        if n == 0:
            break
        if it % 10 == 0:
            now = err + 0.1 * ang
            if now > 0.98 * before:
                break
            before = now
        J = _jacobian(frames, kinds, T[:3, 3])
        Jp = np.ascontiguousarray(J[:3])
        JJ = Jp @ Jp.T
        dq = Jp.T @ np.linalg.solve(JJ + damping * eye3, r_pos)
        if not free_axis:
            z = T[:3, 2].copy()
            P = eye3 - np.outer(z, z)  # the twist about the tool's own Z is free
            # the position's null space: I - Jp⁺ Jp, with a regularisation far below any pose's
            N = eyen - Jp.T @ np.linalg.solve(JJ + 1e-9 * np.trace(JJ) * eye3 + 1e-14 * eye3, Jp)
            Ja = P @ np.ascontiguousarray(J[3:])
            JaN = Ja @ N
            dq = dq + JaN.T @ np.linalg.solve(JaN @ JaN.T + damping * eye3, P @ r_ang - Ja @ dq)
        step = np.linalg.norm(dq)
        if step > 0.3:
            dq *= 0.3 / step
        moved = np.minimum(np.maximum(q + dq, lower), upper)
        if np.max(np.abs(moved - q)) < 1e-7:  # stuck at the closest it gets (a limit, the edge of reach)
            break
        q = moved
    frames, T = forward(placements, kinds, tcp, q)
    r_pos, r_ang, ang = _errors(T, target, axis, free_axis)
    return q, np.linalg.norm(r_pos), ang, False


@njit(cache=True)
def static_torque(placements, kinds, tcp, masses, levers, q, gravity, payload):
    """The joint torques that hold the chain still at q against `gravity` (base frame), with
    `payload` kg at the TCP: what the motors must give, g(q) - Jᵀ f."""
    n = len(kinds)
    frames, T = forward(placements, kinds, tcp, q)
    com = np.empty((n + 1, 3))
    weight = np.empty(n + 1)
    for k in range(n):
        for a in range(3):
            com[k, a] = frames[k, a, 3] + frames[k, a, 0] * levers[k + 1, 0] + frames[k, a, 1] * levers[k + 1, 1] \
                + frames[k, a, 2] * levers[k + 1, 2]
        weight[k] = masses[k + 1]
    com[n] = T[:3, 3]
    weight[n] = payload
    tau = np.zeros(n)
    for i in range(n):
        z, p = frames[i, :3, 2].copy(), frames[i, :3, 3].copy()
        for k in range(i, n + 1):
            f = weight[k] * gravity
            if kinds[i] == 0:
                tau[i] -= z @ np.cross(com[k] - p, f)
            else:
                tau[i] -= z @ f
    return tau


def warm_up() -> float:
    """Load the kernels (numba compiles them on a machine's first run, ~20 s, then reads
    its cache, ~0.1 s), with the argument types the evaluation uses; the seconds it took."""
    import time

    t = time.perf_counter()
    placements, kinds, one = np.eye(4).reshape(1, 4, 4), np.zeros(1, np.int64), np.ones(1)
    target, axis = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0])
    solve_ik(placements, kinds, np.eye(4), -one, one, 0 * one, target, axis, np.bool_(False), 2, 1e-4,
             np.float64(1e-3), 1e-3)
    static_torque(placements, kinds, np.eye(4), np.ones(2), np.zeros((2, 3)), 0 * one, target, 0.0)
    return time.perf_counter() - t
