"""The numeric core of one control step, compiled with numba.

A control step is dozens of operations on 6x7 matrices: in plain numpy each costs about a
microsecond of call overhead, more than its arithmetic. These kernels do the same maths
as plain loops in one compiled call each (NUMBA_DISABLE_JIT=1 runs them as Python).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: eigenvalues of Λ⁻¹ below this fraction of the largest span no reachable direction
REACHABLE = 1e-8


# small dense products (loops beat BLAS calls at these sizes) -------------------------------
@njit(cache=True)
def mm(A, B):
    """A B"""
    m, k = A.shape
    n = B.shape[1]
    C = np.zeros((m, n))
    for i in range(m):
        for l in range(k):
            a = A[i, l]
            for j in range(n):
                C[i, j] += a * B[l, j]
    return C


@njit(cache=True)
def mm_nt(A, B):
    """A Bᵀ"""
    m, k = A.shape
    n = B.shape[0]
    C = np.empty((m, n))
    for i in range(m):
        for j in range(n):
            s = 0.0
            for l in range(k):
                s += A[i, l] * B[j, l]
            C[i, j] = s
    return C


@njit(cache=True)
def mm_tn(A, B):
    """Aᵀ B"""
    k, m = A.shape
    n = B.shape[1]
    C = np.zeros((m, n))
    for l in range(k):
        for i in range(m):
            a = A[l, i]
            for j in range(n):
                C[i, j] += a * B[l, j]
    return C


@njit(cache=True)
def mv(A, x):
    """A x"""
    m, k = A.shape
    y = np.zeros(m)
    for i in range(m):
        s = 0.0
        for l in range(k):
            s += A[i, l] * x[l]
        y[i] = s
    return y


@njit(cache=True)
def mtv(A, x):
    """Aᵀ x"""
    k, m = A.shape
    y = np.zeros(m)
    for l in range(k):
        xl = x[l]
        for i in range(m):
            y[i] += A[l, i] * xl
    return y


# rotations ----------------------------------------------------------------------------------
@njit(cache=True)
def log3(R):
    """Rotation vector of R (inverse of Rodrigues' formula), stable near 0 and π."""
    c = min(1.0, max(-1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    angle = np.arccos(c)
    if angle < 1e-6:
        return 0.5 * w
    if np.pi - angle > 1e-4:
        return (angle / (2.0 * np.sin(angle))) * w
    # near π: axis from the symmetric part, sign from the skew part
    axis = np.empty(3)
    for i in range(3):
        axis[i] = np.sqrt(max(0.0, (R[i, i] + 1.0) / 2.0))
    i = np.argmax(axis)
    for j in range(3):
        if j != i:
            axis[j] = np.copysign(axis[j], R[i, j] + R[j, i])
    if axis[i] * w[i] < 0:
        axis = -axis
    return angle * axis / np.linalg.norm(axis)


@njit(cache=True)
def rotation_error(R_err, free_twist):
    """Error vector of R_err = R_dᵀ R. With the twist about Z free (a pen's yaw) only the
    swing that tilts Z counts, so a yaw mismatch of any size does not leak into roll/pitch."""
    if not free_twist:
        return log3(R_err)
    z0, z1, z2 = R_err[0, 2], R_err[1, 2], R_err[2, 2]
    s = np.hypot(z0, z1)
    if s < 1e-12:
        return np.zeros(3)
    angle = np.arctan2(s, z2)
    return np.array([-z1, z0, 0.0]) * (angle / s)


# impedance ----------------------------------------------------------------------------------
@njit(cache=True)
def reachable_impedance(W, k, zeta):
    """For Λ⁻¹ = W (m x m, PSD) and diagonal stiffness k: the reachable directions U (m x r),
    G_D = Λ_r⁻¹ D_r and s = diag(Λ_r⁻¹), with D_r = Λ_r V diag(2ζ√λ) Vᵀ Λ_r, K_r v = λ Λ_r v,
    VᵀΛ_r V = I: double diagonalisation, on the subspace the arm can actually move in."""
    s, U = np.linalg.eigh(W)
    if s[0] <= REACHABLE * s[-1]:
        keep = s > REACHABLE * s[-1]
        s = s[keep]
        U = np.ascontiguousarray(U[:, keep])
    m, r = U.shape
    root = np.sqrt(s)
    C = np.empty((r, r))  # Λ_r^-½ K_r Λ_r^-½ with K_r = Uᵀ diag(k) U
    for i in range(r):
        for j in range(r):
            acc = 0.0
            for a in range(m):
                acc += U[a, i] * k[a] * U[a, j]
            C[i, j] = root[i] * acc * root[j]
    lam, Q = np.linalg.eigh(C)
    GD = np.empty((r, r))
    for i in range(r):
        for j in range(r):
            acc = 0.0
            for l in range(r):
                acc += Q[i, l] * 2.0 * zeta * np.sqrt(max(lam[l], 0.0)) * Q[j, l]
            GD[i, j] = root[i] * acc / root[j]
    return U, GD, s


@njit(cache=True)
def cartesian_rows(J6, a6, R, p, pose_d, vel_d, acc_d, v, Minv, sel, k, zeta, free_twist, task_mass, gain_d, gain_k,
                   root_w, integral):
    """Rows A δτ ≈ b of a Cartesian impedance task, weighted: ‖A δτ − b‖² is the task's
    ‖J M⁻¹ δτ − ẍ*‖²_W with W = diag(root_w²) over its selected axes.

    Task coordinates: linear in base axes, angular in the frame's own axes, so that K is
    diagonal in the frame of J. J M⁻¹ δτ = (ẍ_d − J̇q̇) − Λ⁻¹(D ė + K (e + z)), Λ never
    inverted; z = integral[0] is the integral term's offset (core.integrate), and this
    state's error e goes into integral[4], by selected axis.
    """
    n = v.shape[0]
    m = sel.shape[0]
    R_err = np.empty((3, 3))  # R_dᵀ R
    for i in range(3):
        for j in range(3):
            R_err[i, j] = pose_d[0, i] * R[0, j] + pose_d[1, i] * R[1, j] + pose_d[2, i] * R[2, j]
    e_rot = rotation_error(R_err, free_twist)
    full = np.empty((4, 6))  # J̇q̇, error, desired velocity, desired acceleration in task axes
    for i in range(3):
        full[0, i], full[1, i], full[2, i], full[3, i] = a6[i], p[i] - pose_d[i, 3], vel_d[i], acc_d[i]
        full[0, 3 + i] = R[0, i] * a6[3] + R[1, i] * a6[4] + R[2, i] * a6[5]
        full[1, 3 + i] = e_rot[i]
        full[2, 3 + i] = R[0, i] * vel_d[3] + R[1, i] * vel_d[4] + R[2, i] * vel_d[5]
        full[3, 3 + i] = R[0, i] * acc_d[3] + R[1, i] * acc_d[4] + R[2, i] * acc_d[5]
    J = np.empty((m, n))
    target = np.empty(m)  # ẍ_d − J̇q̇
    e = np.empty(m)
    edot = np.empty(m)
    for a in range(m):
        row = sel[a]
        for c in range(n):
            if row < 3:
                J[a, c] = J6[row, c]
            else:
                i = row - 3
                J[a, c] = R[0, i] * J6[3, c] + R[1, i] * J6[4, c] + R[2, i] * J6[5, c]
        target[a] = full[3, row] - full[0, row]
        integral[4, a] = full[1, row]
        e[a] = full[1, row] + integral[0, a]
        s = 0.0
        for c in range(n):
            s += J[a, c] * v[c]
        edot[a] = s - full[2, row]
    JM = mm(J, Minv)
    if not task_mass:
        return _weighted(JM, target - gain_d * edot - gain_k * e, root_w)
    U, GD, s = reachable_impedance(mm_nt(JM, J), k, zeta)
    A = mm_tn(U, JM)
    y_dot = mtv(U, edot)
    b = mtv(U, target) - mv(GD, y_dot) - s * mtv(U, k * e)
    if _uniform(root_w):
        return _scaled(A, b, root_w[0])
    # the rows are in the reachable directions U; per-axis weights act in the task's axes
    return _weighted(mm(U, A), mv(U, b), root_w)


@njit(cache=True)
def _uniform(w):
    for i in range(1, w.shape[0]):
        if w[i] != w[0]:
            return False
    return True


@njit(cache=True)
def _scaled(A, b, w):
    if w == 1.0:
        return A, b
    return A * w, b * w


@njit(cache=True)
def _weighted(A, b, root_w):
    """diag(root_w) A, diag(root_w) b."""
    if _uniform(root_w):
        return _scaled(A, b, root_w[0])
    A = A.copy()
    for i in range(A.shape[0]):
        A[i] *= root_w[i]
    return A, b * root_w


@njit(cache=True)
def posture_rows(q, v, M, target, k, zeta, root_w):
    """Joint impedance τ = −k(q − q_t) − D q̇ with D = 2ζ√k·M^½ (double diagonalisation for
    K = kI), as rows W^½ M^-½ δτ ≈ W^½ M^-½ τ: least squares weighted by M⁻¹, which makes the
    task act dynamically consistently below a higher level, and by joint (W = diag(root_w²),
    in the mass-normalised coordinates M^-½ δτ of each joint)."""
    n = q.shape[0]
    w, V = np.linalg.eigh(M)
    Vt_v = mtv(V, v)
    for i in range(n):
        Vt_v[i] *= 2.0 * zeta * np.sqrt(k * max(w[i], 0.0))
    tau = -k * (q - target) - mv(V, Vt_v)
    S = np.empty((n, n))  # M^-½ = V diag(w^-½) Vᵀ, the symmetric root of M⁻¹
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for l in range(n):
                acc += V[i, l] * V[j, l] / np.sqrt(max(w[l], 1e-300))
            S[i, j] = acc
    return _weighted(S, mv(S, tau), root_w)


# limits and QP assembly ---------------------------------------------------------------------
@njit(cache=True)
def _damped_speed(room, influence, gain, a):
    """The fastest approach to a position limit `room` away: gain · room / influence inside
    the influence distance, and outside it the speed from which braking at half of `a`
    comes to `gain` at the influence distance (so the damper is not entered too fast)."""
    if room <= influence:
        return gain * room / influence
    return np.sqrt(gain * gain + a * (room - influence))


@njit(cache=True)
def limit_bounds(q, v, nle, effort, lower, upper, velocity, acceleration, influence, gain, velocity_time, dt,
                 use_pos, use_vel, use_acc, use_tau):
    """Bounds of DAQP's form, lower ≤ [δτ; M⁻¹δτ] ≤ upper: torque box first, then q̈.

    q̈ keeps velocity and position inside their limits after one period; for position the
    velocity must still allow stopping before the limit at full deceleration,
    v ≤ √(2·a_max·room). The dampers (stack.LimitDampers) come on top: within `influence`
    of a position limit the approach speed is at most gain · room / influence, braked down
    to before it is entered (`_damped_speed`), and the velocity limit is approached over
    `velocity_time`. Braking is never asked beyond a_max.
    """
    n = q.shape[0]
    lo, hi = np.empty(2 * n), np.empty(2 * n)
    for i in range(n):
        if use_tau:
            lo[i], hi[i] = -effort[i] - nle[i], effort[i] - nle[i]
        else:
            lo[i], hi[i] = -1e30, 1e30
        a = acceleration[i]
        h = a if use_acc else 1e6
        l = -h
        if use_vel:
            up, down = velocity[i] - v[i], -velocity[i] - v[i]
            h = min(h, up / dt, up / velocity_time[i])
            l = max(l, down / dt, down / velocity_time[i])
        if use_pos:
            above, below = max(upper[i] - q[i], 0.0), max(q[i] - lower[i], 0.0)
            h = min(h, (np.sqrt(2 * a * above) - v[i]) / dt)
            l = max(l, (-np.sqrt(2 * a * below) - v[i]) / dt)
            h = min(h, (_damped_speed(above, influence[i], gain[i], a) - v[i]) / dt)
            l = max(l, (-_damped_speed(below, influence[i], gain[i], a) - v[i]) / dt)
        h = max(h, -a)
        l = min(l, a)
        if l > h:
            l = h = 0.5 * (l + h)
        lo[n + i], hi[n + i] = l, h
    return lo, hi


@njit(cache=True)
def least_squares_terms(A, b, regularisation):
    """H = AᵀA + εI, f = −Aᵀb for DAQP's ½xᵀHx + fᵀx."""
    H = mm_tn(A, A)
    n = H.shape[0]
    eps = regularisation * (np.trace(H) / n + 1.0)
    for i in range(n):
        H[i, i] += eps
    return H, -mtv(A, b)


@njit(cache=True)
def add_priority(G, lo, hi, A, x, tolerance):
    """Constraints of the next level: the old ones plus A x kept within a band of its optimum."""
    y = mv(A, x)
    G2 = np.concatenate((G, A))
    band = tolerance * (1.0 + np.abs(y))
    return G2, np.concatenate((lo, y - band)), np.concatenate((hi, y + band))

