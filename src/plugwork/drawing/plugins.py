"""Runtime plugins of the drawing application: teaching a sheet by hand, and drawing."""

from __future__ import annotations

from typing import Callable

import numpy as np
import pinocchio as pin

from ..runtime import ControllerPlugin, Plugin, Runtime
from .plan import Timeline


class DrawPlugin(Plugin):
    """Feeds a timeline to a frame's Cartesian task, one sample per cycle, and records the
    reference and the measured tip (forward kinematics of the measured joints)."""

    def __init__(self, control: ControllerPlugin, frame: str = "ee_A") -> None:
        self.control = control
        self.frame = frame
        self.timeline: Timeline | None = None
        self.aborted = ""
        self._now = 0.0

    def begin(self, rt: Runtime, timeline: Timeline) -> None:
        self.timeline = timeline
        self.start = rt.time
        self.aborted = ""
        self.actual = np.full_like(timeline.position, np.nan)
        self._bind(rt)

    def _bind(self, rt: Runtime) -> None:
        self.model = rt.robot.dynamics.model
        self.data = self.model.createData()
        self.frame_id = rt.robot.dynamics.frame_id(self.frame)

    @property
    def active(self) -> bool:
        return self.timeline is not None and not self.done and not self.aborted

    @property
    def done(self) -> bool:
        return self.timeline is not None and self._index(self._now) >= len(self.timeline.position)

    def _index(self, t: float) -> int:
        return int(round((t - self.start) / self.timeline.dt))

    def run(self, rt: Runtime, t: float) -> None:
        self._now = t
        if self.timeline is None or self.aborted:
            return
        i = self._index(t)
        tl = self.timeline
        if i >= len(tl.position):
            return
        if i > 0:  # the joints measured now are where the previous sample took the tip
            pin.framesForwardKinematics(self.model, self.data, rt.api.q)
            self.actual[i - 1] = self.data.oMf[self.frame_id].translation
        self.control.controller.track(
            self.frame, tl.position[i], tl.velocity[i], tl.acceleration[i],
            tl.rotation[i], tl.angular_velocity[i], tl.angular_acceleration[i],
        )

    def reshape(self, rt: Runtime) -> None:
        if self.active:
            self.aborted = f"the robot changed to {rt.robot.dof} DOF during the drawing"
        self.timeline = None if self.aborted else self.timeline
        if self.timeline is not None:
            self._bind(rt)


class TeachPlugin(Plugin):
    """Teaching mode: the controller only compensates gravity while a hand guides the tip
    to each point; each point is recorded (forward kinematics of the measured joints) once
    the tip has settled there."""

    def __init__(self, control: ControllerPlugin, hand: Callable[[np.ndarray | None], None], frame: str = "ee_A",
                 settle: float = 0.25, tolerance: float = 0.003, timeout: float = 4.0) -> None:
        self.control, self.hand, self.frame = control, hand, frame
        self.settle, self.tolerance, self.timeout = settle, tolerance, timeout
        self.targets: list[np.ndarray] = []
        self.recorded: list[np.ndarray] = []
        self.failed = ""

    def begin(self, rt: Runtime, targets: list[np.ndarray]) -> None:
        self.targets = [np.asarray(t, float) for t in targets]
        self.recorded = []
        self.failed = ""
        self.control.gravity_only = True
        self.model = rt.robot.dynamics.model
        self.data = self.model.createData()
        self.frame_id = rt.robot.dynamics.frame_id(self.frame)
        self._next(rt)

    def _next(self, rt: Runtime) -> None:
        self._since = rt.time
        self._still = None
        if len(self.recorded) < len(self.targets):
            self.hand(self.targets[len(self.recorded)])
        else:
            self.hand(None)
            self.control.resume(rt)

    @property
    def active(self) -> bool:
        return bool(self.targets) and len(self.recorded) < len(self.targets) and not self.failed

    def run(self, rt: Runtime, t: float) -> None:
        if not self.active:
            return
        pin.framesForwardKinematics(self.model, self.data, rt.api.q)
        p = self.data.oMf[self.frame_id].translation.copy()
        target = self.targets[len(self.recorded)]
        near = np.linalg.norm(p - target) < self.tolerance and np.abs(rt.api.v).max() < 0.02
        if near and self._still is None:
            self._still = t
        elif not near:
            self._still = None
        if self._still is not None and t - self._still >= self.settle:
            self.recorded.append(p)
            self._next(rt)
        elif t - self._since > self.timeout:
            self.failed = f"the hand could not bring the tip to {np.round(target, 3).tolist()} m"
            self.hand(None)
            self.control.resume(rt)
