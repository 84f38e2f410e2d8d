"""Runtime plugins of the drawing application: teaching a sheet by hand, and drawing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pinocchio as pin

from ..errors import PlugworkError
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
        self.pen_now: np.ndarray | None = None  # the reference given this cycle while the pen is down (a recording's)
        self._now = 0.0

    def begin(self, rt: Runtime, timeline: Timeline, frame: str | None = None) -> None:
        """Start drawing a timeline from now, with `frame` (by default the one it was made with)."""
        self.frame = frame or self.frame
        self.timeline = timeline
        self.start = rt.time
        self.aborted = ""
        self.actual = np.full_like(timeline.position, np.nan)
        self._bind(rt)
        self.control.controller.integrate(True)  # the pen meets its trajectory against the joints' friction

    def _bind(self, rt: Runtime) -> None:
        self.model = rt.robot.dynamics.model
        self.data = rt.robot.dynamics.data
        self.frame_id = rt.robot.dynamics.frame_id(self.frame)

    @property
    def active(self) -> bool:
        """Whether a drawing is under way."""
        return self.timeline is not None and not self.done and not self.aborted

    @property
    def done(self) -> bool:
        """Whether the drawing reached its end."""
        return self.timeline is not None and self._index(self._now) >= len(self.timeline.position)

    def _index(self, t: float) -> int:
        return int(round((t - self.start) / self.timeline.dt))

    def run(self, rt: Runtime, t: float) -> None:
        """Move the pen's reference along the timeline and record where the tip is."""
        self._now = t
        self.pen_now = None
        if self.timeline is None or self.aborted:
            return
        i = self._index(t)
        tl = self.timeline
        if i >= len(tl.position):
            if self.control.controller.integrating:  # the end: no more integral growth, compliant again
                self.control.controller.integrate(False)
            return
        if tl.pen_down[i]:
            self.pen_now = tl.position[i]
        if i > 0:  # the joints measured now are where the previous sample took the tip
            pin.framesForwardKinematics(self.model, self.data, rt.api.q)
            self.actual[i - 1] = self.data.oMf[self.frame_id].translation
        self.control.controller.track(
            self.frame, tl.position[i], tl.velocity[i], tl.acceleration[i],
            tl.rotation[i], tl.angular_velocity[i], tl.angular_acceleration[i],
        )

    def reshape(self, rt: Runtime) -> None:
        """A change of the robot aborts a drawing under way."""
        if self.active:
            self.aborted = f"the robot changed to {rt.robot.dof} DOF during the drawing"
        self.timeline = None if self.aborted else self.timeline
        if self.timeline is not None:
            self._bind(rt)


@dataclass(frozen=True)
class TaughtPoint:
    """A recorded point (base frame, m), the tip that recorded it, and the robot it was
    recorded with (model version, DOF)."""

    position: np.ndarray
    model_version: int
    dof: int
    frame: str = "ee_A"


class TeachPlugin(Plugin):
    """Teaching mode: the controller only compensates gravity (with light damping) so that
    a hand can guide any tip; `record` stores where a tip is now, from the forward
    kinematics of the measured joints. It is never told where the hand is going: any three
    points recorded with one tip that are not on one line make that tip's sheet. Points are
    positions in the base frame, so they survive a reconfiguration; each says which tip and
    which robot taught it. `frame` is the tip a call without one means."""

    def __init__(self, control: ControllerPlugin, frame: str = "ee_A") -> None:
        self.control, self.frame = control, frame
        self.taught: list[TaughtPoint] = []
        self.active = False

    def points_of(self, frame: str | None = None) -> list[TaughtPoint]:
        """The points recorded with a tip (by default `frame`), oldest first."""
        frame = frame or self.frame
        return [p for p in self.taught if p.frame == frame]

    @property
    def points(self) -> list[TaughtPoint]:
        """The points recorded with the default tip, oldest first."""
        return self.points_of()

    @property
    def recorded(self) -> list[np.ndarray]:
        """The positions recorded with the default tip, oldest first."""
        return [p.position for p in self.points]

    def begin(self, rt: Runtime) -> None:
        """Teaching mode: gravity compensation only, so that a hand can guide the tip."""
        self.control.free()
        self.active = True
        self._bind(rt)

    def _bind(self, rt: Runtime) -> None:
        self.model = rt.robot.dynamics.model
        self.data = rt.robot.dynamics.data

    def tip(self, rt: Runtime, frame: str | None = None) -> np.ndarray:
        """A tip's measured position now (base frame)."""
        pin.framesForwardKinematics(self.model, self.data, rt.api.q)
        return self.data.oMf[rt.robot.dynamics.frame_id(frame or self.frame)].translation.copy()

    def record(self, rt: Runtime, frame: str | None = None) -> np.ndarray:
        """Record where a tip is now (forward kinematics of the measured joints)."""
        frame = frame or self.frame
        p = self.tip(rt, frame)
        self.taught.append(TaughtPoint(p, rt.version, rt.robot.dof, frame))
        return p

    def undo(self, frame: str | None = None) -> TaughtPoint:
        """Forget the last point recorded with a tip; says so when there is none."""
        mine = self.points_of(frame)
        if not mine:
            raise PlugworkError(f"teaching: no recorded point of {frame or self.frame} to undo")
        last = mine[-1]
        self.taught = [p for p in self.taught if p is not last]
        return last

    def clear(self, frame: str | None = None) -> None:
        """Forget the points recorded with a tip."""
        frame = frame or self.frame
        self.taught = [p for p in self.taught if p.frame != frame]

    def sheet(self, frame: str | None = None):
        """The sheet of the last three points recorded with a tip (origin, +x, +y); says why not."""
        from .sheet import Sheet

        mine = [p.position for p in self.points_of(frame)]
        if len(mine) < 3:
            raise PlugworkError(f"teaching: a sheet needs three points recorded with {frame or self.frame} "
                                f"(origin, +x, +y); {len(mine)} recorded")
        return Sheet.from_points(*mine[-3:])

    def end(self, rt: Runtime) -> None:
        """Back to the stack, holding where the hand left the robot."""
        if self.active:
            self.active = False
            self.control.resume(rt)

    def reshape(self, rt: Runtime) -> None:
        """Follow the new robot's tip frame (the points stay: they are places in the base frame)."""
        self.active = False
        self._bind(rt)

    def start(self, rt: Runtime) -> None:
        """Bind to the first robot."""
        self._bind(rt)


#: how long a person's eye averages the tip's position when judging that it rests (s)
LOOK_S = 0.03


def guide(rt: Runtime, hand: Callable[[np.ndarray | None], None], teach: TeachPlugin, target: np.ndarray, *,
          settle: float = 0.25, tolerance: float = 0.003, timeout: float = 6.0) -> None:
    """What a person does in simulation: guide the tip to `target` by hand until it rests
    there, then let go. The teach plugin sees only the measured joints; the person judges
    rest as a person would, on the tip as it looks over a few tens of milliseconds (a
    quantised encoder makes the tip's position jitter by micrometres from cycle to cycle)."""
    hand(np.asarray(target, float))
    start, still = rt.time, None
    seen = teach.tip(rt)
    blend = min(1.0, rt.period / LOOK_S)
    while True:
        rt.cycle()
        last, seen = seen, seen + blend * (teach.tip(rt) - seen)
        speed = float(np.linalg.norm(seen - last)) / rt.period
        tip = seen
        # the tip rests (the arm may still drift slowly in its null space, where no hand holds it)
        near = np.linalg.norm(tip - target) < tolerance and speed < 0.005
        still = (still if still is not None else rt.time) if near else None
        if still is not None and rt.time - still >= settle:
            break
        if rt.time - start > timeout:
            hand(None)
            raise PlugworkError(f"teaching: the hand could not bring the tip to {np.round(target, 3).tolist()} m")
    hand(None)
