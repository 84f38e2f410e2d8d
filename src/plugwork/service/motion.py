"""Smooth motions the application asks for: a joint pose, a Cartesian reference, new gains.

Every motion is a minimum-jerk profile within the catalog's limits, fed to the controller
one sample per cycle, so a request never makes the torque jump; then it settles
(service.settling), and its arrival is reported once it has.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..runtime import ControllerPlugin, Plugin, Runtime
from .settling import Settle, goals_of

#: joint moves use this fraction of each joint's velocity and acceleration limits
JOINT_SPEED_SCALE = 0.5
#: Cartesian references move at most this fast (m/s, m/s², rad/s)
CARTESIAN_SPEED, CARTESIAN_ACCEL, ANGULAR_SPEED = 0.2, 0.8, 0.8
#: gains change over this long (s)
GAIN_RAMP_S = 0.3
#: a settled move's offsets are kept up this seldom (cycles): a settling step costs about
#: what a controller step does (44 us median on arm4_pen), and a robot at rest needs it seldom
SETTLED_EVERY = 10

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def min_jerk(s: float) -> tuple[float, float, float]:
    """s(τ), ds/dτ, d²s/dτ² of the minimum-jerk profile for τ in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3


def joint_move_duration(dq: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> float:
    """The shortest min-jerk time for which every joint stays within the scaled limits."""
    d = np.abs(dq)
    t = np.maximum(1.875 * d / (JOINT_SPEED_SCALE * velocity), np.sqrt(5.774 * d / (JOINT_SPEED_SCALE * acceleration)))
    return float(max(t.max(initial=0.0), 0.2))


def cartesian_move_duration(dp: float, dangle: float) -> float:
    """A duration for a Cartesian move that keeps within the speed limits."""
    return float(max(1.875 * dp / CARTESIAN_SPEED, np.sqrt(5.774 * dp / CARTESIAN_ACCEL), 1.875 * dangle / ANGULAR_SPEED, 0.2))


@dataclass
class _JointMove:
    start: float
    duration: float
    q0: np.ndarray
    q1: np.ndarray


@dataclass
class _CartesianMove:
    frame: str
    start: float
    duration: float
    p0: np.ndarray
    p1: np.ndarray
    R0: np.ndarray
    axis_angle: np.ndarray  # rotation from R0 to R1, in base axes (R1 = exp(w) R0)


@dataclass
class _GainRamp:
    start: float
    k0: np.ndarray
    k1: np.ndarray
    z0: float
    z1: float


class MotionPlugin(Plugin):
    """Runs before the controller each cycle and moves its references."""

    def __init__(self, control: ControllerPlugin) -> None:
        self.control = control
        self.joint: _JointMove | None = None
        self.cartesian: dict[str, _CartesianMove] = {}
        self.ramp: _GainRamp | None = None
        self.settle: Settle | None = None

    @property
    def moving(self) -> bool:
        """Whether a move is under way, or settling."""
        return self.joint is not None or bool(self.cartesian) or self.settling

    @property
    def spent(self) -> bool:
        """Whether the last move's settling pushed as far as its bounds let it."""
        return self.settle is not None and self.settle.spent

    @property
    def settling(self) -> bool:
        """Whether the last move's references still creep towards its goal."""
        return self.settle is not None and not self.settle.done

    def clear(self) -> None:
        """Stop any move (the references stay where they are)."""
        self.joint, self.cartesian, self.settle = None, {}, None

    def start(self, rt: Runtime) -> None:
        """Bind to the first robot."""
        self._bind(rt)

    def reshape(self, rt: Runtime) -> None:
        """A change of the robot ends any move."""
        self.clear()
        self._bind(rt)

    def _bind(self, rt: Runtime) -> None:
        self.model = rt.robot.dynamics.model
        self.data = rt.robot.dynamics.data

    # requests (called in the loop thread, between cycles) ----------------------------------
    def move_joints(self, rt: Runtime, q1: np.ndarray, duration: float) -> None:
        """Start a joint move from where the robot is."""
        self.cartesian, self.settle = {}, None
        self.joint = _JointMove(rt.time, duration, rt.api.q.copy(), np.array(q1, float))

    def move_frame(self, rt: Runtime, frame: str, pose: np.ndarray, duration: float) -> None:
        """Start a Cartesian move of a frame from its reference (offset as settling left it:
        no jump; the new goal is exact)."""
        self.joint, self.settle = None, None
        ref = self.control.controller.reference(frame).pose
        R0 = ref[:3, :3].copy()
        w = pin.log3(pose[:3, :3] @ R0.T)
        self.cartesian[frame] = _CartesianMove(frame, rt.time, duration, ref[:3, 3].copy(), pose[:3, 3].copy(), R0, w)

    def set_gains(self, rt: Runtime, stiffness: np.ndarray, damping_ratio: float) -> None:
        """Ramp the Cartesian gains to new values."""
        k0, z0 = self.control.controller.gains()
        self.ramp = _GainRamp(rt.time, np.array(k0, float), np.array(stiffness, float), z0, damping_ratio)

    # every cycle -------------------------------------------------------------------------------
    def run(self, rt: Runtime, t: float) -> None:
        """Advance the move under way."""
        ctl = self.control.controller
        if self.ramp is not None:
            r = self.ramp
            s = min(1.0, (t - r.start) / GAIN_RAMP_S)
            if s >= 1.0 or rt.stats.cycles % 10 == 0:  # rebinding tasks costs; 30 steps are smooth enough
                ctl.set_gains(r.k0 + s * (r.k1 - r.k0), r.z0 + s * (r.z1 - r.z0))
            if s >= 1.0:
                self.ramp = None
        if self.control.gravity_only:
            return
        if self.joint is not None:
            self._joint_step(ctl, t)
        for frame, m in list(self.cartesian.items()):
            tau = (t - m.start) / m.duration
            s, ds, dds = min_jerk(tau)
            dp = m.p1 - m.p0
            R = pin.exp3(s * m.axis_angle) @ m.R0
            ctl.track(frame, m.p0 + s * dp, ds / m.duration * dp, dds / m.duration**2 * dp,
                      R, ds / m.duration * m.axis_angle, dds / m.duration**2 * m.axis_angle)
            if tau >= 1.0:
                del self.cartesian[frame]
                if not self.cartesian:  # every frame's reference at its goal: settle them all
                    self.settle = Settle(t, goals_of(ctl, self.model, self.data))
        if self.settle is not None:  # once settled, the offsets are kept up every SETTLED_EVERY cycles
            every = SETTLED_EVERY if self.settle.done else 1
            if every == 1 or rt.stats.cycles % every == 0:
                self.settle.step(ctl, self.model, self.data, rt.api.q, rt.api.v, t, every * rt.period)

    def _joint_step(self, ctl, t: float) -> None:
        m = self.joint
        tau = (t - m.start) / m.duration
        s, ds, dds = min_jerk(tau)
        dq = m.q1 - m.q0
        q, v, a = m.q0 + s * dq, ds / m.duration * dq, dds / m.duration**2 * dq
        ctl.set_posture(q)
        pin.forwardKinematics(self.model, self.data, q, v, a)
        pin.updateFramePlacements(self.model, self.data)
        for task in ctl.cartesian_tasks:
            oMf = self.data.oMf[task.frame_id]
            vel = pin.getFrameVelocity(self.model, self.data, task.frame_id, _LWA)
            acc = pin.getFrameClassicalAcceleration(self.model, self.data, task.frame_id, _LWA)
            ctl.track(task.frame, oMf.translation, vel.linear, acc.linear, oMf.rotation, vel.angular, acc.angular)
        if tau >= 1.0:
            self.joint = None
            self.settle = Settle(t, goals_of(ctl, self.model, self.data, m.q1))


#: a move has arrived when every joint is slower than this (rad/s) after its profile's end
SETTLED_SPEED = 0.01
#: ... or this long after it (s): then it reports where it stopped
SETTLE_TIMEOUT = 2.0
#: closer than this to the target (m, rad) is "arrived"; farther is "stopped short"
ARRIVED_POSITION, ARRIVED_JOINT = 0.002, 0.01


@dataclass
class MoveWatch:
    """A move the application asked for, watched until the robot rests after its profile:
    then one sentence says how close it came (what a person asks: did it get there?)."""

    kind: str  # "joint" or "cartesian"
    end: float  # when the profile ends (loop time, s)
    target: np.ndarray  # q (joint), or the frame's position (cartesian)
    frame: str | None = None
    axis: np.ndarray | None = None  # the frame's Z at the target, if the move turned it

    def report(self, t: float, q: np.ndarray, v: np.ndarray, tip: tuple[np.ndarray, np.ndarray] | None,
               spent: bool = False) -> dict | None:
        """None while the move is under way; then the arrival event's fields. `spent`: its
        settling spent its offsets (then friction is not what holds it short)."""
        why = _SPENT if spent else _WHY
        if t < self.end or (np.abs(v).max(initial=0.0) > SETTLED_SPEED and t < self.end + SETTLE_TIMEOUT):
            return None
        if self.kind == "joint":
            off = float(np.abs(q - self.target).max())
            ok = off <= ARRIVED_JOINT
            what = f"{1e3 * off:.1f} mrad from the target on the worst joint"
            return {"arrived": ok, "error_mrad": 1e3 * off,
                    "message": f"{'arrived' if ok else 'stopped short'}: {what}" + ("" if ok else why)}
        p, R = tip
        off = float(np.linalg.norm(p - self.target))
        ok = off <= ARRIVED_POSITION
        what = f"{1e3 * off:.1f} mm from the target"
        fields = {"arrived": ok, "error_mm": 1e3 * off}
        if self.axis is not None:
            deg = float(np.degrees(np.arccos(np.clip(R[:, 2] @ self.axis, -1.0, 1.0))))
            what += f", axis {deg:.1f}° off"
            fields["axis_error_deg"] = deg
        return {**fields, "message": f"{'arrived' if ok else 'stopped short'}: {what}" + ("" if ok else why)}


_WHY = " (the joints' friction holds against the controller's stiffness; a stiffer gain brings it closer)"
_SPENT = (" (settling pushed as far as it may: the joints cannot reach this pose as asked, e.g. with this "
            "orientation, or something holds the arm)")
