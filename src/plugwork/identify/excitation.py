"""Exciting joint trajectories: a Fourier series per joint (Swevers et al.), windowed so the
robot leaves and comes back to where it is at rest, chosen among seeded random candidates
for the conditioning of the regressor, within the joint limits and a safe workspace."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import IdentificationError
from ..model.robot import RobotModel

HARMONICS = 5
RAMP_S = 1.5  # in and out of the motion, smoothly


@dataclass(frozen=True)
class Workspace:
    """Where the robot may go while it is excited: every body above `z_min` (base frame, m),
    joints `margin` inside their limits, speeds and accelerations below `speed` of theirs."""

    z_min: float = 0.10
    margin: float = 0.15  # rad
    speed: float = 0.5  # fraction of each joint's velocity and acceleration limits
    amplitude: float = 0.9  # rad: the largest excursion from the start


@dataclass(frozen=True)
class Excitation:
    """A periodic joint trajectory chosen for the regressor's conditioning, within the workspace."""

    q0: np.ndarray
    a: np.ndarray  # (n, HARMONICS) sine coefficients of the velocity
    b: np.ndarray  # cosine coefficients
    omega: float  # base frequency (rad/s)
    duration: float
    condition: float  # of the prior-scaled regressor over the trajectory

    def sample(self, t: float | np.ndarray):
        """q, v, a at time(s) t (shape (len(t), n) for an array)."""
        t = np.atleast_1d(np.asarray(t, float))
        l = np.arange(1, HARMONICS + 1)
        wl = self.omega * l
        S, C = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))
        f = S @ (self.a / wl).T - C @ (self.b / wl).T
        df = C @ self.a.T + S @ self.b.T
        ddf = -S @ (self.a * wl).T + C @ (self.b * wl).T
        s, ds, dds = _window(t, self.duration)
        q = self.q0 + s[:, None] * f
        v = ds[:, None] * f + s[:, None] * df
        acc = dds[:, None] * f + 2 * ds[:, None] * df + s[:, None] * ddf
        return q, v, acc


def _window(t: np.ndarray, T: float):
    """0 -> 1 over RAMP_S, 1 -> 0 over the last RAMP_S (quintic smoothstep), with derivatives."""
    def smooth(x):
        x = np.clip(x, 0, 1)
        return 10 * x**3 - 15 * x**4 + 6 * x**5, (30 * x**2 - 60 * x**3 + 30 * x**4), (60 * x - 180 * x**2 + 120 * x**3)

    up, dup, ddup = smooth(t / RAMP_S)
    dn, ddn, dddn = smooth((T - t) / RAMP_S)
    inside_up = (t > 0) & (t < RAMP_S)
    inside_dn = (t > T - RAMP_S) & (t < T)
    s = up * dn
    ds = np.where(inside_up, dup / RAMP_S, 0) * dn - up * np.where(inside_dn, ddn / RAMP_S, 0)
    dds = (np.where(inside_up, ddup / RAMP_S**2, 0) * dn - 2 * np.where(inside_up, dup / RAMP_S, 0)
           * np.where(inside_dn, ddn / RAMP_S, 0) + up * np.where(inside_dn, dddn / RAMP_S**2, 0))
    return s, ds, dds


def _bodies_low(robot: RobotModel, data, q: np.ndarray, z_min: float) -> bool:
    model = robot.dynamics.model
    pin.framesForwardKinematics(model, data, q)
    return any(data.oMf[i].translation[2] < z_min for i in range(len(model.frames)) if model.frames[i].parentJoint > 1)


def design_excitation(robot: RobotModel, q0: np.ndarray, duration: float, *, seed: int = 0, candidates: int = 24,
                      workspace: Workspace = Workspace()) -> Excitation:
    """The best-conditioned of `candidates` seeded random trajectories that stay safe."""
    from . import friction_model as FM
    from .estimate import Dataset, _regressor

    if duration < 2 * RAMP_S + 2:
        raise IdentificationError(f"an excitation of {duration} s is too short: at least {2 * RAMP_S + 2:.0f} s")
    n = robot.dof
    lo = np.array([j.lower for j in robot.joints]) + workspace.margin
    hi = np.array([j.upper for j in robot.joints]) - workspace.margin
    if ((q0 < lo) | (q0 > hi)).any():
        k = int(np.argmax((q0 < lo) | (q0 > hi)))
        raise IdentificationError(f"joint {robot.joints[k].name} is at {q0[k]:.3f} rad, within {workspace.margin} rad "
                                  "of its limit: move the robot away from its limits before identifying")
    vmax = workspace.speed * np.array([j.velocity for j in robot.joints])
    amax = workspace.speed * np.array([j.acceleration for j in robot.joints])
    period = min(duration - 2 * RAMP_S, 10.0)
    omega = 2 * np.pi / period
    grid = np.linspace(0, duration, int(duration * 50))
    probe = np.linspace(0, duration, 120)
    rng = np.random.default_rng(seed)
    data = robot.dynamics.model.createData()
    best: Excitation | None = None
    best_rank = 0
    for _ in range(candidates):
        decay = 1.0 / np.arange(1, HARMONICS + 1)
        a = rng.normal(size=(n, HARMONICS)) * decay
        b = rng.normal(size=(n, HARMONICS)) * decay
        ex = Excitation(q0, a, b, omega, duration, np.inf)
        q, v, acc = ex.sample(grid)
        dq = np.abs(q - q0).max(axis=0)
        room = np.minimum(np.minimum(hi - q0, q0 - lo), workspace.amplitude)
        k = np.min([room / np.maximum(dq, 1e-9), vmax / np.maximum(np.abs(v).max(axis=0), 1e-9),
                    amax / np.maximum(np.abs(acc).max(axis=0), 1e-9)], axis=0)
        for _shrink in range(6):
            ex = Excitation(q0, a * k[:, None], b * k[:, None], omega, duration, np.inf)
            q = ex.sample(grid[::5])[0]
            if not any(_bodies_low(robot, data, qi, workspace.z_min) for qi in q):
                break
            k = k * 0.7
        else:
            continue
        qp, vp, ap = ex.sample(probe)
        ds = Dataset(qp, vp, ap, np.zeros_like(qp))
        A = np.hstack([_regressor(robot, ds), FM.columns(ds.v, ds.tau, 1.0)[:, FM.base_columns(robot.dof)]])
        A = A[:, np.abs(A).max(axis=0) > 1e-9]
        s = np.linalg.svd(A / np.linalg.norm(A, axis=0), compute_uv=False)
        rank = int((s > 1e-8 * s[0]).sum())
        cond = float(s[0] / s[rank - 1])
        if best is None or (rank, -cond) > (best_rank, -best.condition):
            best, best_rank = Excitation(q0, ex.a, ex.b, omega, duration, cond), rank
    if best is None:
        raise IdentificationError(f"no excitation stays above z = {workspace.z_min} m from this pose: "
                                  "move the robot up or lower the workspace floor")
    return best
