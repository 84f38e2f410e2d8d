"""The moves desk: gains, joint moves and Cartesian references a client asks for, each
checked before it reaches the loop, and watched until the robot rests to say how close it
came."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..model.ik import check_line
from ..spatial import swing, transform
from .modes import Mode, Refused
from .motion import MotionPlugin, MoveWatch, cartesian_move_duration, joint_move_duration

if TYPE_CHECKING:
    from ..runtime import Runtime
    from .host import Door

#: bounds of what a client may ask (the catalog's limits bound the rest)
MAX_LINEAR_STIFFNESS, MAX_ANGULAR_STIFFNESS = 5000.0, 100.0


class MotionDesk:
    """Moves: the motion plugin's profiles, and the watch over the last move asked."""

    def __init__(self, door: "Door", plugin: MotionPlugin) -> None:
        self.door, self.plugin = door, plugin
        self._watch: MoveWatch | None = None

    def set_gains(self, stiffness, damping_ratio: float) -> dict:
        """New Cartesian gains, ramped in the loop."""
        k = np.asarray(stiffness, float)
        if np.any(k < 0) or np.any(k[:3] > MAX_LINEAR_STIFFNESS) or np.any(k[3:] > MAX_ANGULAR_STIFFNESS) or not k.any():
            raise Refused(f"stiffness: each of x, y, z within 0..{MAX_LINEAR_STIFFNESS:g} N/m, roll, pitch, yaw within "
                          f"0..{MAX_ANGULAR_STIFFNESS:g} N m/rad, and one at least above 0", 422)
        current = np.asarray(self.plugin.control.controller.gains()[0])
        if not current.size:
            raise Refused("the stack has no cartesian_impedance task: its position and pen-axis tasks keep the "
                          "stiffness their file gives", 409)
        if (current > 0).tolist() != (k > 0).tolist():
            raise Refused("stiffness: an axis cannot be freed or bound while the robot runs (0 must stay 0, "
                          "and a held axis above 0)", 422)

        def fn(rt):
            self.plugin.set_gains(rt, k, damping_ratio)
            self.door.event("gains", f"gains: stiffness {', '.join(f'{x:g}' for x in k)} (N/m, N m/rad), "
                            f"damping ratio {damping_ratio:g}, ramped over 0.3 s", stiffness=k.tolist(),
                            damping_ratio=damping_ratio)
            return {"stiffness": k.tolist(), "damping_ratio": damping_ratio}
        return self.door.call(fn)

    def move_joints(self, q: list[float] | None, home: bool, duration: float | None) -> dict:
        """Move the joints to `q` in `duration` seconds (within the limits)."""
        robot = self.door.rt.robot
        if home == (q is not None):
            raise Refused("give either q or home: true", 422)
        target = robot.q_home if home else np.asarray(q, float)
        if len(target) != robot.dof:
            raise Refused(f"q: the robot has {robot.dof} joints, got {len(target)} values", 422)
        for j, x in zip(robot.joints, target):
            if not j.lower <= x <= j.upper:
                raise Refused(f"q: {j.name} = {x:g} is outside its limits [{j.lower:g}, {j.upper:g}]", 422)
        vel = np.array([j.velocity for j in robot.joints])
        acc = np.array([j.acceleration for j in robot.joints])
        version = self.door.rt.version

        def fn(rt):
            self._ready(rt, version)
            shortest = joint_move_duration(target - rt.api.q, vel, acc)
            if duration is not None and duration < shortest:
                raise Refused(f"duration: {duration:g} s is too short within the joint limits; at least {shortest:.2f} s", 422)
            T = duration or shortest
            self.plugin.move_joints(rt, target, T)
            self._watch = MoveWatch("joint", rt.time + T, target.copy())
            return {"duration_s": T, "q": target.tolist()}
        return self.door.call(fn)

    def move_frame(self, frame: str, position, rpy, duration: float | None, axis=None) -> dict:
        """Move a frame to a pose in `duration` seconds, reach checked first."""
        robot = self.door.rt.robot
        controller = self.plugin.control.controller
        if frame not in controller.frames:
            tips = ", ".join(c.tip for c in robot.chains)
            raise Refused(f"frame: {frame!r} is not a task frame of this robot; its task frames: {tips}", 422)
        ref = controller.reference(frame).pose.copy()
        goal = ref.copy()
        goal[:3, 3] = position
        if rpy is not None and axis is not None:
            raise Refused("give rpy or axis, not both", 422)
        if rpy is not None:
            goal = transform(position, rpy)
        elif axis is not None:
            a = np.asarray(axis, float)
            if np.linalg.norm(a) < 1e-9:
                raise Refused("axis: a direction, not (0, 0, 0)", 422)
            goal[:3, :3] = swing(ref[:3, 2], a / np.linalg.norm(a)) @ ref[:3, :3]
        oriented = rpy is not None or axis is not None
        check_line(robot, frame, ref[:3, 3], goal[:3, 3], goal[:3, 2] if oriented else None, q0=self.door.state.q,
                   start_axis=ref[:3, 2])
        angle = float(np.linalg.norm(pin.log3(goal[:3, :3] @ ref[:3, :3].T)))
        shortest = cartesian_move_duration(float(np.linalg.norm(goal[:3, 3] - ref[:3, 3])), angle)
        if duration is not None and duration < shortest:
            raise Refused(f"duration: {duration:g} s is too short for the speed limits; at least {shortest:.2f} s", 422)
        version = self.door.rt.version

        def fn(rt):
            self._ready(rt, version)
            T = duration or shortest
            self.plugin.move_frame(rt, frame, goal, T)
            self._watch = MoveWatch("cartesian", rt.time + T, goal[:3, 3].copy(), frame,
                                    goal[:3, 2].copy() if oriented else None)
            return {"duration_s": T}
        return self.door.call(fn)

    def _ready(self, rt: "Runtime", version: int) -> None:
        """A move starts from running, on the robot it was checked for."""
        self.door.require(Mode.RUNNING)
        if rt.version != version:
            raise Refused("the robot changed while the request was on its way; ask again")

    # the loop's hooks -------------------------------------------------------------------------
    def observe(self, rt: "Runtime") -> None:
        """Once the robot rests after its profile, say how close the move came."""
        watch, state = self._watch, self.door.state
        if watch is None or state is None or self.plugin.moving:
            return
        tip = state.tips.get(watch.frame) if watch.frame else None
        arrival = watch.report(rt.time, rt.api.q, rt.api.v, tip, self.plugin.spent)
        if arrival is not None:
            self._watch = None
            self.door.event("arrived", arrival.pop("message"), **arrival)

    def on_mode(self, rt: "Runtime", before: Mode, after: Mode) -> None:
        """A change of mode ends the move (and says so when it was still watched)."""
        if self._watch is not None and after != before:
            self._watch = None
            self.door.event("arrived", f"move ended early: the robot went from {before} to {after}", arrived=False)
        self.plugin.clear()
