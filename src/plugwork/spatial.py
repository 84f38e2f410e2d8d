"""Rigid transforms as 4x4 numpy arrays; roll-pitch-yaw as in URDF (fixed axes X, Y, Z)."""

from __future__ import annotations

import numpy as np
from pinocchio import Quaternion, exp3
from pinocchio import rpy as _rpy

Transform = np.ndarray

_EPS = 1e-15


def transform(xyz, rpy) -> Transform:
    """4×4 homogeneous transform of a translation and URDF roll-pitch-yaw angles."""
    T = np.eye(4)
    T[:3, :3] = _rpy.rpyToMatrix(np.asarray(rpy, dtype=float))
    T[:3, 3] = xyz
    return T


def rot_z(angle: float) -> Transform:
    """4×4 rotation about Z: a mount rotation Ω."""
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def xyz_rpy(T: Transform) -> tuple[np.ndarray, np.ndarray]:
    """Split a transform for a URDF origin; values below 1e-15 become exact zeros."""
    xyz = np.where(np.abs(T[:3, 3]) < _EPS, 0.0, T[:3, 3])
    R = np.where(np.abs(T[:3, :3]) < _EPS, 0.0, T[:3, :3])
    rpy = np.asarray(_rpy.matrixToRpy(R))
    rpy = np.where(np.abs(rpy) < _EPS, 0.0, rpy)
    return xyz, rpy


def fmt(values) -> str:
    """Shortest round-trip text of floats, without negative zeros: same numbers, same bytes."""
    return " ".join(repr(float(v) + 0.0) for v in values)


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, as MJCF writes it."""
    x, y, z, w = Quaternion(np.asarray(R, dtype=float)).coeffs()
    q = np.array([w, x, y, z])
    q = -q if q[0] < 0 else q
    return np.where(np.abs(q) < _EPS, 0.0, q)


def swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector a to unit vector b (3x3)."""
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        return exp3(np.pi * perp / np.linalg.norm(perp))
    return exp3(axis / s * np.arctan2(s, c))
