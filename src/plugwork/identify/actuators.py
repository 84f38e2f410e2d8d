"""What a drive gives for what it is told: each joint's torque sensor read against the torque
the master sent, some cycles earlier. The ratio is the actuator's gain (its torque constant
over the catalog's, as the sensor sees it), the intercept the sensor's offset, the shift the
bus's delay. The controller divides by the gain; the offset is the sensor's, not friction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .filtering import smooth, uniform

MAX_DELAY = 4  # cycles tried


@dataclass(frozen=True)
class Calibration:
    """Per joint: measured ≈ gain · sent(delay cycles before) + offset."""

    gain: np.ndarray
    offset: np.ndarray  # N m
    gain_std: np.ndarray
    delay: int  # cycles, the same for the whole bus


def calibrate(sent: np.ndarray, measured: np.ndarray, at: np.ndarray, period: float,
              usable: np.ndarray) -> Calibration:
    """`sent` and `measured` one row per recorded cycle, `at` its place on the robot's cycle
    grid; `usable`: the grid's cycles to judge on (filtering.judged). Both go through the
    identification's filter first."""
    s = smooth(uniform(sent, at), period)
    m = smooth(uniform(measured, at), period)
    at = np.flatnonzero(usable)
    at = at[at >= MAX_DELAY]
    best = None
    for d in range(MAX_DELAY + 1):
        fits = [_line(s[at - d, k], m[at, k]) for k in range(s.shape[1])]
        error = sum(f[3] for f in fits)
        if best is None or error < best[0]:
            best = (error, d, fits)
    _, delay, fits = best
    gain, offset, std, _ = (np.array(x) for x in zip(*fits))
    return Calibration(gain, offset, std, delay)


def _line(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    """y ≈ a x + b: (a, b, std of a, residual sum of squares)."""
    A = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    rss = float(r @ r)
    dof = max(1, len(y) - 2)
    cov = np.linalg.pinv(A.T @ A) * rss / dof
    return float(coef[0]), float(coef[1]), float(np.sqrt(max(cov[0, 0], 0.0))), rss
