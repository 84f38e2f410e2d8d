"""Positions and torques as identification wants them: on one time grid, low-pass filtered
forward and backward (no phase lag) by the same filter, velocities and accelerations taken
from the filtered positions, then decimated (the parallel filtering of the identification
literature: Gautier 1997, Swevers et al. 2007).

A raw finite difference of a quantised encoder turns micro-radians of jitter into
accelerations of tens of rad/s²; the excitation moves below 2 Hz, so a 4th-order
Butterworth at FILTER_HZ leaves the motion and removes most of the noise.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

FILTER_HZ = 10.0  # Hz: the low-pass's cutoff, five times the excitation's highest harmonic
ORDER = 4


def uniform(values: np.ndarray, cycles: np.ndarray) -> np.ndarray:
    """`values` (one row per recorded cycle) on every cycle from the first to the last, the
    missing ones interpolated linearly (the filter needs one sample per period)."""
    grid = np.arange(cycles[0], cycles[-1] + 1)
    if len(grid) == len(cycles):
        return values
    return np.column_stack([np.interp(grid, cycles, values[:, k]) for k in range(values.shape[1])])


def smooth(values: np.ndarray, period: float, cutoff_hz: float = FILTER_HZ) -> np.ndarray:
    """The zero-phase low-pass of each column (forward, then backward). Each end is padded
    with the quadratic that fits its first samples, so that a record which starts or ends
    in motion keeps its velocity and acceleration there (the usual odd padding flips the
    curvature, and the filter then rings for a tenth of a second)."""
    nyquist = 0.5 / period
    if cutoff_hz >= nyquist or len(values) < 3:
        return values.copy()
    sos = butter(ORDER, cutoff_hz / nyquist, output="sos")
    pad = int(3 / (cutoff_hz * period))
    fit = min(len(values), settle_samples(period, cutoff_hz))
    t = np.arange(fit, dtype=float)
    head = np.vander(np.arange(-pad, 0, dtype=float), 3) @ np.polyfit(t, values[:fit], 2)
    tail = np.vander(np.arange(fit, fit + pad, dtype=float), 3) @ np.polyfit(t, values[len(values) - fit:], 2)
    out = sosfiltfilt(sos, np.concatenate([head, values, tail]), axis=0, padlen=0)
    return out[pad:pad + len(values)]


def derivatives(q: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of (filtered) positions by central differences."""
    v = np.gradient(q, period, axis=0)
    return v, np.gradient(v, period, axis=0)


def settle_samples(period: float, cutoff_hz: float = FILTER_HZ) -> int:
    """Samples at each end of a record, and around a gap, that the filter's transient spoils."""
    return int(np.ceil(0.5 / (cutoff_hz * period)))


def near(marked: np.ndarray, reach: int) -> np.ndarray:
    """Whether each sample is within `reach` samples of a marked one (what the filter smears)."""
    return np.convolve(marked.astype(float), np.ones(2 * reach + 1), mode="same") > 0
