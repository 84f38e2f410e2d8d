"""Positions and torques as identification wants them: on one time grid, low-pass filtered
forward and backward (no phase lag) by the same filter, velocities and accelerations taken
from the filtered positions, then decimated (the parallel filtering of the identification
literature: Gautier 1997, Swevers et al. 2007).

A raw finite difference of a quantised encoder turns micro-radians of jitter into
accelerations of tens of rad/s²; the excitation moves below 2 Hz, so a 4th-order
Butterworth at FILTER_HZ leaves the motion and removes most of the noise.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.signal import butter, sosfiltfilt

FILTER_HZ = 10.0  # Hz: the low-pass's cutoff, five times the excitation's highest harmonic
ORDER = 4
GAP_SETTLED = 0.01  # of a step: where the filter's transient around a gap ends
STALL = 2.0  # periods between two recorded cycles from which the master was stalled, not late


def robot_cycles(stamps: np.ndarray, cycles: np.ndarray, period: float) -> np.ndarray:
    """Each recorded row's place on the grid of the robot's cycles, from 0. A row is one
    cycle after the last unless the master counted more (lost frames) or the wall clock says
    that STALL periods or more passed: a master stalled for 20 ms counts one cycle, but the
    drives ran on, holding, for twenty, and the filter must not take those 20 ms for one. A
    frame late by less is one cycle, as drives see it (one frame, one drive cycle; with
    distributed clocks, the inputs of the SYNC0 before it)."""
    gaps = np.diff(stamps) / period
    walled = np.where(gaps >= STALL, np.rint(gaps), 1).astype(np.int64)
    return np.concatenate([[0], np.cumsum(np.maximum(np.diff(cycles), walled))])


def uniform(values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """`values` (one row per recorded cycle, `at` its place on the grid: robot_cycles) on
    every cycle from the first to the last, the missing ones interpolated linearly (the
    filter needs one sample per period; judged leaves their neighbourhood out)."""
    grid = np.arange(at[0], at[-1] + 1)
    if len(grid) == len(at):
        return values
    return np.column_stack([np.interp(grid, at, values[:, k]) for k in range(values.shape[1])])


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


def judged(at: np.ndarray, on_time: np.ndarray, period: float, cutoff_hz: float = FILTER_HZ) -> np.ndarray:
    """The grid's cycles (see robot_cycles) whose filtered values can be believed: recorded,
    on time (`on_time`, per row), and beyond the filter's transient from a missing cycle
    and from the record's ends."""
    ok = np.zeros(at[-1] - at[0] + 1, dtype=bool)
    ok[(at - at[0])[on_time]] = True
    lost = np.ones(len(ok), dtype=bool)
    lost[at - at[0]] = False
    ok &= ~near(lost, gap_reach(period, cutoff_hz))
    edge = settle_samples(period, cutoff_hz)
    ok[:edge] = ok[len(ok) - edge:] = False
    return ok


@lru_cache(maxsize=8)
def gap_reach(period: float, cutoff_hz: float = FILTER_HZ) -> int:
    """Samples either side of a missing stretch that the filter spoils. What the stretch held
    is unknown, a step as far as the filter is concerned, and the zero-phase filter's answer
    to a step comes within GAP_SETTLED of it only this far away (120 ms at 10 Hz): the
    filter's half period (settle_samples) is its central lobe only: over SOEM on a busy
    machine, with that reach around the stalls, a joint's held-out residual was 0.93 N m
    against 0.10 with this one."""
    if cutoff_hz >= 0.5 / period:
        return 1
    n = 8 * settle_samples(period, cutoff_hz)
    step = np.repeat([0.0, 1.0], n)
    error = np.abs(sosfiltfilt(butter(ORDER, cutoff_hz * 2 * period, output="sos"), step, padlen=0) - step)
    return max(1, int(np.flatnonzero(error > GAP_SETTLED).max()) - n + 1)


def near(marked: np.ndarray, reach: int) -> np.ndarray:
    """Whether each sample is within `reach` samples of a marked one (what the filter smears)."""
    return np.convolve(marked.astype(float), np.ones(2 * reach + 1), mode="same") > 0
