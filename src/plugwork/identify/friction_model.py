"""Joint friction laws that identification may choose between, by what the data says.

Every joint has viscous and Coulomb friction. Three terms may join them, each kept on a joint
only when it lowers that joint's held-out residual significantly (beyond what the samples'
own scatter explains):

- `offset`: a constant torque while the joint moves; a torque sensor's offset and a Coulomb
  friction larger in one direction than in the other look the same to the data;
- `stribeck`: static friction above Coulomb's, falling off with speed as exp(-(v/vs)²);
- `load`: friction that grows with the torque the joint transmits.
"""

from __future__ import annotations

import numpy as np

from ..catalog.units import FRICTION_SMOOTHING, friction_torque

BASE = ("viscous", "coulomb")
OPTIONAL = ("offset", "stribeck", "load")
TERMS = BASE + OPTIONAL
#: the Stribeck speeds tried (rad/s); the data picks one for the robot
STRIBECK_SPEEDS = (0.03, 0.06, 0.12)
#: a term is kept when it lowers the joint's held-out mean squared residual by this fraction at least...
MIN_GAIN = 0.03
#: ...and by this many standard errors of that mean
SIGNIFICANCE = 3.0


def columns(v: np.ndarray, tau: np.ndarray, stribeck_speed: float, sign: np.ndarray | None = None) -> np.ndarray:
    """(samples·nv) x len(TERMS)·nv: each term's column for each joint, on that joint's rows
    only; `sign`: the direction of motion as filtered with the torques (default: from `v`)."""
    N, n = v.shape
    sign = np.tanh(v / FRICTION_SMOOTHING) if sign is None else sign
    per_term = (v, sign, np.ones_like(v), sign * np.exp(-((v / stribeck_speed) ** 2)), np.abs(tau) * sign)
    F = np.zeros((N, n, len(TERMS) * n))
    idx = np.arange(n)
    for t, values in enumerate(per_term):
        F[:, idx, len(TERMS) * idx + t] = values
    return F.reshape(N * n, len(TERMS) * n)


def torque(params: dict[str, float], v: np.ndarray, tau: np.ndarray, stribeck_speed: float) -> np.ndarray:
    """A joint's friction torque under one law (the terms it lacks are zero): the controller's
    feedforward law, and the load term it leaves out."""
    p = {t: params.get(t, 0.0) for t in TERMS}
    return (friction_torque(p["viscous"], p["coulomb"], v, p["stribeck"], stribeck_speed, p["offset"])
            + p["load"] * np.abs(tau) * np.tanh(v / FRICTION_SMOOTHING))


def base_columns(n: int) -> np.ndarray:
    """Which of `columns`' columns are viscous and Coulomb friction (n joints)."""
    return np.flatnonzero(np.arange(len(TERMS) * n) % len(TERMS) < len(BASE))


def better(with_term: np.ndarray, without: np.ndarray, correlation: int) -> bool:
    """Whether squared residuals `with_term` are significantly below `without` (paired, on the
    same held-out samples; `correlation`: samples per independent one after filtering)."""
    d = with_term - without
    if len(d) < 2:
        return False
    se = float(np.std(d, ddof=1)) / np.sqrt(max(1.0, len(d) / correlation))
    base = float(np.mean(without))
    return float(np.mean(d)) < -max(SIGNIFICANCE * se, MIN_GAIN * base)
