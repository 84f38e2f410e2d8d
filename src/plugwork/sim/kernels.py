"""The realistic plant's per-step arithmetic in compiled loops: a few dozen small numpy calls
a step cost more than MuJoCo's step itself, and the loop that runs the plant also serves the
web app. Each kernel writes where it is told (MuJoCo's own arrays, by address)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def friction_levels(qvel, vadr, transmitted, warmth, viscous, coulomb, asymmetry, load, static, speed,
                    braked, brake, damping_out, loss_out):
    """Joint k's damping and friction loss, written at damping_out[vadr[k]], loss_out[vadr[k]]:
    Coulomb friction larger one way (asymmetry), growing with the transmitted torque (load),
    above it at rest falling off with speed (static / Stribeck), all scaled by `warmth`; a
    braked joint gets the brake's damping."""
    for k in range(vadr.shape[0]):
        v = qvel[vadr[k]]
        sign = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
        level = warmth[k] * coulomb[k] * (1.0 + asymmetry[k] * sign) + load[k] * abs(transmitted[k])
        x = v / speed[k]
        loss_out[vadr[k]] = level * (1.0 + (static[k] - 1.0) * np.exp(-x * x))
        damping_out[vadr[k]] = brake if braked[k] else warmth[k] * viscous[k]


@njit(cache=True)
def encoder_read(qpos, qadr, qvel, vadr, per_step, unit, exact, alpha, dt, noise, draw, last, velocity,
                 q_out, v_out):
    """Each joint's encoder reading (the nearest step) and the drive's velocity estimate (the
    difference of readings through a first-order filter) plus noise; `last` and `velocity`
    carry the filter's state. An exact joint reads the true state."""
    for k in range(qadr.shape[0]):
        q = qpos[qadr[k]]
        if exact[k]:
            reading = q
            velocity[k] = qvel[vadr[k]]
        else:
            reading = np.round(q * per_step[k]) * unit[k]
            velocity[k] += alpha[k] * ((reading - last[k]) / dt - velocity[k])
        last[k] = reading
        q_out[k] = reading
        v_out[k] = velocity[k] + draw[k] * noise[k]


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels now, not in the first cycle of a loop
    that real time is waiting on: an emulator that stalls for seconds there misses the master's
    frames."""
    one, at = np.zeros(1), np.zeros(1, dtype=np.int64)
    friction_levels(one, at, one, np.ones(1), one, one, one, one, np.ones(1), np.ones(1), np.zeros(1, dtype=np.bool_),
                    0.0, np.zeros(1), np.zeros(1))
    encoder_read(one, at, one, at, np.ones(1), np.ones(1), np.zeros(1, dtype=np.bool_), one, 1e-3, one, one,
                 np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
