"""The numeric step in one compiled call: every task's rows, the limits, and the stack of
DAQP solves, from the state Pinocchio computed.

Each crossing between Python and compiled code costs about a microsecond (argument checks,
boxing each array returned); a step made of a dozen kernel calls and two calls of DAQP's
Python wrapper spent more there than in its arithmetic. Here Python makes the Pinocchio
calls and one call of `step`; `step` calls DAQP's C entry `daqp_quadprog` directly (the
symbol DAQP's Python extension exports), with the problem and result structs of DAQP's
`types.h` and `api.h` laid out in int64 buffers. It computes exactly what `Controller.problem`
and `qp.solve_levels` describe in plain Python (tests/test_control.py holds the two equal).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import daqp
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from ..catalog.units import FRICTION_SMOOTHING
from .avoidance import with_pairs
from .kernels import add_priority, cartesian_rows, least_squares_terms, limit_bounds, posture_rows

from .qp import REGULARISATION

#: the address of DAQP's `void daqp_quadprog(DAQPResult*, DAQPProblem*, DAQPSettings*)`
QUADPROG = ctypes.cast(ctypes.CDLL(daqp.__file__).daqp_quadprog, ctypes.c_void_p).value

# DAQPProblem (daqp 0.11, x86-64): int n, m, ms; pointers H, f, A, bupper, blower, sense,
# break_points; int nh, problem_type: 80 bytes. DAQPResult: x, lam, fval, soft_slack, int
# exitflag, iter, nodes, solve_time, setup_time: 64 bytes, exitflag at byte 32.
PROBLEM_WORDS, RESULT_WORDS, EXITFLAG_INT = 10, 8, 8

CARTESIAN, POSTURE = 0, 1
#: the integral term: an axis more than PUSHED bands off is pushed, and its offset fades in PUSHED_FADE_S
PUSHED, PUSHED_FADE_S = 10.0, 0.05


@intrinsic
def _call3(typingctx, fn, a, b, c):
    """Call the C function at address `fn` with three pointer arguments (given as integers)."""
    sig = types.void(fn, a, b, c)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr, ptr])
        callee = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(callee, [builder.inttoptr(x, ptr) for x in args[1:]])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def quadprog(fn, H, f, A, upper, lower, sense, x, lam, problem, result):
    """DAQP on ½xᵀHx + fᵀx, lower ≤ [x; A x] ≤ upper (simple bounds first), default settings:
    the solution into x; returns DAQP's exit flag."""
    ints = problem.view(np.int32)
    ints[0], ints[1], ints[2] = H.shape[0], upper.shape[0], upper.shape[0] - A.shape[0]
    problem[2], problem[3], problem[4] = H.ctypes.data, f.ctypes.data, A.ctypes.data
    problem[5], problem[6], problem[7] = upper.ctypes.data, lower.ctypes.data, sense.ctypes.data
    problem[8], problem[9] = 0, 0  # no hierarchy, a QP
    result[:] = 0
    result[0], result[1] = x.ctypes.data, lam.ctypes.data
    _call3(fn, result.ctypes.data, problem.ctypes.data, 0)
    return result.view(np.int32)[EXITFLAG_INT]


@njit(cache=True)
def _level_rows(first, last, kinds, index, q, v, M, Minv, J, acc, pose, cart_f, cart_i, zeta, ref_pose, ref_motion,
                integral, posture_target, posture_gains, posture_weights):
    """The rows of tasks first..last-1 of the stack, stacked."""
    parts_A = []
    parts_b = []
    for t in range(first, last):
        k = index[t]
        if kinds[t] == CARTESIAN:
            m = cart_i[k, 6]
            A, b = cartesian_rows(J[k], acc[k], pose[k, :3, :3], pose[k, :3, 3], ref_pose[k], ref_motion[k, 0],
                                  ref_motion[k, 1], v, Minv, cart_i[k, :m], cart_f[k, 0, :m], zeta[k],
                                  cart_i[k, 7] != 0, cart_i[k, 8] != 0, cart_f[k, 1, :m], cart_f[k, 2, :m],
                                  cart_f[k, 3, :m], integral[k])
        else:
            A, b = posture_rows(q, v, M, posture_target[k], posture_gains[k, 0], posture_gains[k, 1],
                                posture_weights[k])
        parts_A.append(A)
        parts_b.append(b)
    if len(parts_A) == 1:
        return parts_A[0], parts_b[0]
    rows = 0
    for A in parts_A:
        rows += A.shape[0]
    A_all, b_all = np.empty((rows, q.shape[0])), np.empty(rows)
    r = 0
    for i in range(len(parts_A)):
        h = parts_A[i].shape[0]
        A_all[r:r + h] = parts_A[i]
        b_all[r:r + h] = parts_b[i]
        r += h
    return A_all, b_all


@njit(cache=True)
def step(q, v, M, Minv, nle, J, acc, pose, cart_f, cart_i, zeta, ref_pose, ref_motion, integral, posture_target,
         posture_gains, posture_weights, levels, joints, flags, avoid, avoid_d, damper, dt, tolerance, fn, problem,
         result):
    """τ = δτ + n(q, q̇) for one state, and (0, 0); or (level, DAQP exit flag) of the level
    that failed (τ empty); or (-1, 0) when τ is beyond a torque limit or not a number.

    Cartesian task k: `J[k]`, `acc[k]` (LOCAL_WORLD_ALIGNED) and `pose[k]` of its frame;
    `cart_i[k]` = selected axes (first cart_i[k, 6] of 6), free twist, task mass;
    `cart_f[k]` = stiffness, damping gain, stiffness gain, √weight of the selected axes;
    `integral[k]` = the integral term's state (its error is written, its offset read: `integrate`);
    `ref_pose[k]`, `ref_motion[k]` = (velocity, acceleration) of its reference. Posture task k:
    `posture_target[k]`, `posture_gains[k]` = (stiffness, damping ratio), `posture_weights[k]`
    = √weight by joint. `levels` = number
    of levels L, L + 1 offsets into the task list, then the tasks' kinds and their indices.
    `joints` = effort, lower, upper, velocity, acceleration, then the friction law: viscous,
    Coulomb, Stribeck, its speed, offset, then the limit dampers' influence, gain and velocity
    time (rows, by joint); `flags` = use position, velocity,
    acceleration, torque limits; friction. `avoid`, `avoid_d`: J_d and d of the pairs of links
    within the influence distance (control.avoidance; none when no pair is near), `damper` =
    influence, safety, gain, braking.
    """
    n = q.shape[0]
    if flags[4]:
        sign = np.tanh(v / FRICTION_SMOOTHING)
        nle = (nle + joints[5] * v + joints[6] * sign + joints[7] * sign * np.exp(-((v / joints[8]) ** 2))
               + joints[9] * np.abs(sign))
    lower, upper = limit_bounds(q, v, nle, joints[0], joints[1], joints[2], joints[3], joints[4], joints[10], joints[11],
                                joints[12], dt,
                                flags[0] != 0, flags[1] != 0, flags[2] != 0, flags[3] != 0)
    L = levels[0]
    kinds, index = levels[L + 2:], levels[L + 2 + levels[L + 1]:]
    G = Minv
    if avoid.shape[0]:
        G, lower, upper = with_pairs(Minv, lower, upper, avoid, avoid_d, v, dt, damper)
    x = np.empty(n)
    for lev in range(L):
        A, b = _level_rows(levels[1 + lev], levels[2 + lev], kinds, index, q, v, M, Minv, J, acc, pose, cart_f,
                           cart_i, zeta, ref_pose, ref_motion, integral, posture_target, posture_gains, posture_weights)
        H, f = least_squares_terms(A, b, REGULARISATION)
        m = upper.shape[0]
        flag = quadprog(fn, H, f, G, upper, lower, np.zeros(m, np.int32), x, np.empty(m), problem, result)
        if flag < 1:
            return np.empty(0), lev + 1, flag
        if lev < L - 1:
            G, lower, upper = add_priority(G, lower, upper, A, x, tolerance)
    tau = x + nle
    for i in range(n):
        if not abs(tau[i]) <= joints[0, i] * (1.0 + 1e-9):  # and NaN
            return tau, -1, 0
        tau[i] = min(max(tau[i], -joints[0, i]), joints[0, i])  # DAQP's own tolerance, not past the limit
    return tau, 0, 0


@njit(cache=True)
def integrate(integral, cart_i, dt):
    """After a step whose torque is applied: each Cartesian task's integral offset z += e·dt/T_i
    per selected axis, with e taken within its band and z within its limit (both against
    windup: a large transient, a reference step, adds little). An axis more than PUSHED bands
    off is pushed (a hand, an obstacle): its offset fades instead, so that the arm stays
    compliant. integral[k] = z, 1/T_i, limit, band, and the error e the step's rows saw."""
    fade = np.exp(-dt / PUSHED_FADE_S)
    for k in range(integral.shape[0]):
        for a in range(cart_i[k, 6]):
            rate = integral[k, 1, a]
            if rate > 0.0:
                band, limit, e = integral[k, 3, a], integral[k, 2, a], integral[k, 4, a]
                if abs(e) > PUSHED * band:
                    integral[k, 0, a] *= fade
                    continue
                z = integral[k, 0, a] + rate * dt * min(max(e, -band), band)
                integral[k, 0, a] = min(max(z, -limit), limit)


def check_daqp() -> None:
    """One small QP through DAQP's C entry and through its Python one: the same answer, or
    the installed DAQP's structs are not the ones `quadprog` fills (raises ControlError)."""
    from .stack import ControlError

    H, f = np.array([[2.0, 0.5], [0.5, 1.0]]), np.array([-1.0, 0.3])
    A, upper = np.array([[1.0, 1.0]]), np.array([0.4, 0.4, 0.5])
    lower = -upper
    sense = np.zeros(3, np.int32)
    x = np.full(2, np.nan)  # what a solver that does not write it leaves
    flag = quadprog(QUADPROG, H, f, A, upper, lower, sense, x, np.empty(3), np.zeros(PROBLEM_WORDS, np.int64),
                    np.zeros(RESULT_WORDS, np.int64))
    ref, _, ref_flag, _ = daqp.solve(H, f, A, upper, lower, sense)
    if flag != ref_flag or not np.allclose(x, ref, rtol=0, atol=1e-12):
        raise ControlError(f"DAQP {getattr(daqp, '__version__', '')} lays out its problem differently from 0.11: "
                           "install daqp 0.11 (pip install 'daqp>=0.11,<0.12')")


@dataclass
class Buffers:
    """What `step` reads besides the state, laid out once per robot shape."""

    J: np.ndarray
    acc: np.ndarray
    pose: np.ndarray
    problem: np.ndarray
    result: np.ndarray

    @classmethod
    def of(cls, n_cartesian: int, nv: int) -> "Buffers":
        """Buffers for `n_cartesian` tasks on a model with `nv` velocities."""
        return cls(np.zeros((n_cartesian, 6, nv)), np.zeros((n_cartesian, 6)), np.zeros((n_cartesian, 4, 4)),
                   np.zeros(PROBLEM_WORDS, np.int64), np.zeros(RESULT_WORDS, np.int64))
