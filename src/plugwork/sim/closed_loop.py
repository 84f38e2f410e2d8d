"""Controller and plant in a loop at the plant's rate, with everything logged."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..control import Controller
from ..control.trajectory import Sample
from .plant import Plant

Trajectory = Callable[[float], Sample]


@dataclass
class LoopLog:
    """A closed-loop run: states, references, torques and each step's time."""

    time: np.ndarray
    reference: dict[str, np.ndarray]  # frame -> (steps, 3) reference positions
    actual: dict[str, np.ndarray]  # frame -> (steps, 3) positions in the plant
    q: np.ndarray
    v: np.ndarray
    tau_commanded: np.ndarray
    tau_applied: np.ndarray
    step_s: np.ndarray  # controller step wall time per cycle
    fallback: np.ndarray  # bool per cycle
    wall_s: float

    @property
    def real_time_factor(self) -> float:
        """Simulated time over wall time."""
        return float(self.time[-1] + (self.time[1] - self.time[0])) / self.wall_s if self.wall_s > 0 else float("inf")

    def error(self, frame: str) -> np.ndarray:
        """The tracking error of a frame, per sample."""
        return np.linalg.norm(self.actual[frame] - self.reference[frame], axis=1)


def run(
    controller: Controller,
    plant: Plant,
    duration: float,
    trajectories: dict[str, Trajectory] | None = None,
    on_step: Callable[[int, float], None] | None = None,
) -> LoopLog:
    """Run for `duration` seconds of plant time; each trajectory drives one frame's position
    (orientation stays at the reference the controller holds). `on_step(k, t)` runs before each cycle."""
    trajectories = trajectories or {}
    frames = controller.frames
    steps = int(round(duration * plant.config.rate_hz))
    n = controller.robot.dof
    log = LoopLog(
        time=np.arange(steps) * plant.dt,
        reference={f: np.empty((steps, 3)) for f in frames},
        actual={f: np.empty((steps, 3)) for f in frames},
        q=np.empty((steps, n)), v=np.empty((steps, n)),
        tau_commanded=np.empty((steps, n)), tau_applied=np.empty((steps, n)),
        step_s=np.empty(steps), fallback=np.zeros(steps, bool), wall_s=0.0,
    )
    sites = [(f, plant.model.site(f).id) for f in frames]
    refs = [(f, controller.reference(f)) for f in frames]
    state = plant.state()
    clock = time.perf_counter
    t_start = clock()
    for k in range(steps):
        t = k * plant.dt
        if on_step is not None:
            on_step(k, t)
        for f, traj in trajectories.items():
            s = traj(t)
            controller.track(f, s.position, s.velocity, s.acceleration)
        t0 = clock()
        tau = controller.step(state.q, state.v)
        log.step_s[k] = clock() - t0
        log.fallback[k] = controller.status.mode == "fallback"
        for f, ref in refs:
            log.reference[f][k] = ref.pose[:3, 3]
        log.q[k], log.v[k] = state.q, state.v
        log.tau_commanded[k] = tau
        state = plant.step(tau)
        log.tau_applied[k] = plant.applied
        for f, sid in sites:
            log.actual[f][k] = plant.site_position(sid)
    log.wall_s = clock() - t_start
    return log
