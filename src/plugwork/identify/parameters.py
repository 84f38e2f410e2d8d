"""A rigid body's ten dynamic parameters θ = (m, m·c, I about the origin: xx xy yy xz yz zz),
the order of Pinocchio's regressors, and what keeps them physical.

θ is linear in the data: moving a body to another frame is a 10x10 matrix, so one body's
regressor columns are its joint's columns times that matrix. A θ is physically consistent
exactly when its pseudo-inertia J = [[Σ, h], [hᵀ, m]] (Σ = tr(I)/2·1 − I) is positive
definite (Wensing et al., 2017); this also implies the triangle inequality. The log-Cholesky
coordinates (J = L Lᵀ, log on L's diagonal) reach every such θ and no other.
"""

from __future__ import annotations

import numpy as np

NAMES = ("m", "mcx", "mcy", "mcz", "ixx", "ixy", "iyy", "ixz", "iyz", "izz")
_SYM = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
_TRIL = np.tril_indices(4)


def _skew(p: np.ndarray) -> np.ndarray:
    return np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])


def theta_of(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """θ of a body given as mass, CoM and inertia about the CoM (body axes)."""
    c = np.asarray(com, float)
    I_o = inertia_com + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([mass, *(mass * c), *(I_o[i, j] for i, j in _SYM)])


def _split(theta: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    m, h = theta[0], theta[1:4]
    I = np.empty((3, 3))
    for k, (i, j) in enumerate(_SYM):
        I[i, j] = I[j, i] = theta[4 + k]
    return m, h, I


def body_of(theta: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, CoM and inertia about the CoM of a θ with positive mass."""
    m, h, I_o = _split(theta)
    c = h / m
    return float(m), c, I_o - m * (c @ c * np.eye(3) - np.outer(c, c))


def moved(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The 10x10 matrix taking θ in a frame B to θ in a frame A, B placed in A at (R, p)."""
    out = np.empty((10, 10))
    for k in range(10):
        e = np.zeros(10)
        e[k] = 1.0
        m, h, I = _split(e)
        Rh = R @ h
        I_a = R @ I @ R.T - _skew(Rh) @ _skew(p) - _skew(p) @ _skew(Rh) - m * _skew(p) @ _skew(p)
        out[:, k] = [m, *(Rh + m * p), *(I_a[i, j] for i, j in _SYM)]
    return out


def pseudo_inertia(theta: np.ndarray) -> np.ndarray:
    """The 4×4 pseudo-inertia of θ: positive definite exactly when the body is physical."""
    m, h, I = _split(theta)
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def consistent(theta: np.ndarray, margin: float = 0.0) -> bool:
    """Physically consistent: the pseudo-inertia's smallest eigenvalue above `margin`."""
    return bool(np.linalg.eigvalsh(pseudo_inertia(theta))[0] > margin)


def from_pseudo(J: np.ndarray) -> np.ndarray:
    """θ of a pseudo-inertia matrix."""
    Sigma, h, m = J[:3, :3], J[:3, 3], J[3, 3]
    I = np.trace(Sigma) * np.eye(3) - Sigma
    return np.array([m, *h, *(I[i, j] for i, j in _SYM)])


def log_cholesky(theta: np.ndarray) -> np.ndarray:
    """The 10 log-Cholesky coordinates of a consistent θ."""
    L = np.linalg.cholesky(pseudo_inertia(theta))
    L[np.diag_indices(4)] = np.log(np.diag(L))
    return L[_TRIL]


def from_log_cholesky(phi: np.ndarray) -> np.ndarray:
    """θ of log-Cholesky parameters: every value gives a physical body."""
    L = np.zeros((4, 4))
    L[_TRIL] = phi
    L[np.diag_indices(4)] = np.exp(np.diag(L))
    return from_pseudo(L @ L.T)
