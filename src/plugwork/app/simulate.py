"""`plugwork sim`: one robot, the stack, a Cartesian move, the MuJoCo plant in the loop."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control import Controller, StackSpec
from ..control.trajectory import MinJerk
from ..errors import PlugworkError
from ..model.ik import check_line
from ..model.robot import RobotModel
from ..sim import Plant, PlantConfig
from ..sim.closed_loop import LoopLog, run
from ..spatial import transform

#: Cartesian moves of `plugwork sim` stay within these (m/s, m/s²)
MOVE_SPEED, MOVE_ACCEL = 0.25, 1.0


@dataclass
class SimResult:
    """A `plugwork sim` run: the log, the move and the figures."""

    robot: RobotModel
    frame: str
    target: np.ndarray
    move_s: float
    log: LoopLog
    saturated_steps: int

    @property
    def simulated_s(self) -> float:
        """Seconds simulated."""
        return float(self.log.time[-1] + self.log.time[1])

    @property
    def completed(self) -> bool:
        """False when --duration ended the run before the move did."""
        return self.simulated_s + 1e-9 >= self.move_s

    def figures(self) -> dict:
        """The figures as plain data (`--json`)."""
        err = self.log.error(self.frame)
        end = float(np.linalg.norm(self.log.actual[self.frame][-1] - self.target))
        return {
            "dof": self.robot.dof,
            "frame": self.frame,
            "move_s": self.move_s,
            "simulated_s": self.simulated_s,
            "completed": self.completed,
            # distance to the target when the run ended; only a final error if the move completed
            "final_error_m": end if self.completed else None,
            "error_at_end_m": end,
            "max_error_m": float(err.max()),
            "step_us_median": float(np.median(self.log.step_s) * 1e6),
            "step_us_p99": float(np.percentile(self.log.step_s, 99) * 1e6),
            "real_time_factor": self.log.real_time_factor,
            "fallbacks": int(self.log.fallback.sum()),
            "saturated_steps": self.saturated_steps,
        }

    def summary(self) -> str:
        """The figures for a person."""
        f = self.figures()
        if self.completed:
            end = f"final error {f['error_at_end_m'] * 1e3:.3f} mm"
        else:
            end = (f"CUT SHORT: the run ended {self.simulated_s:.2f} s into a {self.move_s:.2f} s move "
                   f"(raise --duration); {f['error_at_end_m'] * 1e3:.3f} mm from the target when it ended")
        return (
            f"{self.robot.dof} DOF, {self.frame} to {np.round(self.target, 4).tolist()} (base frame) "
            f"in a {self.move_s:.2f} s move, {self.simulated_s:.2f} s simulated\n"
            f"  {end}, max tracking error {f['max_error_m'] * 1e3:.3f} mm\n"
            f"  controller step median {f['step_us_median']:.1f} us, p99 {f['step_us_p99']:.1f} us; "
            f"real-time factor {f['real_time_factor']:.1f}; fallbacks {f['fallbacks']}; "
            f"saturated steps {f['saturated_steps']}"
        )


def simulate(
    robot: RobotModel,
    spec: StackSpec,
    plant_config: PlantConfig,
    duration: float,
    *,
    target: list[float] | None = None,
    offset: list[float] | None = None,
    frame: str | None = None,
) -> SimResult:
    """Start at home, move `frame` (default the first task frame) along a min-jerk line."""
    controller = Controller(robot, spec, period=1.0 / plant_config.rate_hz)
    frame = frame or controller.frames[0]
    if frame not in controller.frames:
        raise PlugworkError(f"--frame {frame}: not a task frame of this robot; its task frames: {', '.join(controller.frames)}")
    start = controller.reference(frame).pose.copy()
    axis = None  # a position target: the tool's orientation is the controller's best effort
    if target is not None:
        goal = np.asarray(target[:3], float)
        if len(target) == 6:
            pose = transform(goal, target[3:])
            axis = pose[:3, 2]
    else:
        goal = start[:3, 3] + np.asarray(offset, float)
    check_line(robot, frame, start[:3, 3], goal, axis)
    if target is not None and len(target) == 6:
        controller.set_reference(frame, pose)
    plant = Plant(robot, plant_config)
    plant.reset(robot.q_home)
    move = MinJerk.within(start[:3, 3], goal, MOVE_SPEED, MOVE_ACCEL)
    log = run(controller, plant, duration, {frame: move})
    return SimResult(robot, frame, goal, move.duration, log, plant.saturated_steps)


def plot(result: SimResult, path: Path) -> None:
    """Reference against actual, per axis, into an image file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log = result.log
    ref, act = log.reference[result.frame], log.actual[result.frame]
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for i, name in enumerate("xyz"):
        axes[i].plot(log.time, ref[:, i], "--", label="reference")
        axes[i].plot(log.time, act[:, i], label="actual")
        axes[i].set_ylabel(f"{name} [m]")
    axes[0].legend(loc="best")
    axes[0].set_title(f"{result.frame}: {result.robot.dof}-DOF robot, reference vs actual (base frame)")
    axes[3].plot(log.time, log.error(result.frame) * 1e3)
    axes[3].set_ylabel("error [mm]")
    axes[3].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110, format=path.suffix.lower().lstrip("."))
    plt.close(fig)


def record(result: SimResult, path: Path):
    """The run as a recording, written after it (an unpaced simulation has no loop to
    disturb): the plant's joints and applied torques, the commanded torques, the links."""
    from ..record import Recorder

    recorder = Recorder(path)
    recorder.robot(0.0, result.robot)
    log = result.log
    joints = np.stack([log.q, log.v, log.tau_applied, log.tau_commanded], axis=1)  # cycle x (q, v, tau, command) x dof
    for k, t in enumerate(log.time):
        recorder.cycle(float(t), joints[k])
    return recorder.close()
