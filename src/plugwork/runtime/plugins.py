"""Plugins run in order every cycle; the controller is one of them."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..control import Controller, StackSpec

if TYPE_CHECKING:
    from .loop import Runtime


class Plugin:
    """start / run / stop, and `reshape` after the robot changed (nothing hard-coded per robot)."""

    def start(self, rt: "Runtime") -> None:
        """Called once the first model is installed."""

    def run(self, rt: "Runtime", t: float) -> None:
        """Called every cycle the robot is not held, in order."""

    def reshape(self, rt: "Runtime") -> None:
        """Called after a reconfiguration, with the new model installed."""

    def observe(self, rt: "Runtime", t: float) -> None:
        """Called every cycle, held or not, once the torques went out (`rt.command`: what
        was asked of the drives, zero while they hold); for a plugin that records."""

    def stop(self, rt: "Runtime") -> None:
        """Called when the runtime stops."""


class ControllerPlugin(Plugin):
    """The stack-of-tasks controller: writes the cycle's torque. With `gravity_only` it only
    compensates gravity, with `damping` (1/s, times each joint's inertia): light for teaching,
    so a hand can guide it, stronger for holding."""

    TEACH_DAMPING = 2.0  # 1/s, times each joint's inertia
    HOLD_DAMPING = 10.0

    def __init__(self, spec: StackSpec) -> None:
        self.spec = spec
        self.controller: Controller | None = None
        self.gravity_only = False
        self.yielded = False  # another plugin writes the torque (an excitation): the stack waits
        self.damping = self.TEACH_DAMPING

    def free(self, damping: float = TEACH_DAMPING) -> None:
        """Gravity compensation and joint damping only."""
        self.gravity_only, self.damping = True, damping

    def step_aside(self) -> None:
        """Another plugin writes the torque (an excitation) until `resume`: no QP meanwhile."""
        self.yielded = True

    def resume(self, rt: "Runtime") -> None:
        """Back to the stack, holding where the robot is now."""
        self.gravity_only = self.yielded = False
        self.controller.hold(rt.api.q)
        self.controller.set_posture(rt.api.q)

    def start(self, rt: "Runtime") -> None:
        """Bind the stack to the first robot."""
        self.controller = Controller(rt.robot, self.spec, period=rt.period)
        self.controller.reshape(rt.robot, rt.api.q)

    def reshape(self, rt: "Runtime") -> None:
        """Rebind the same stack to the new robot, starting where it stands."""
        self.controller.reshape(rt.robot, rt.api.q)

    def run(self, rt: "Runtime", t: float) -> None:
        """This cycle's torques (gravity compensation only while `free`; none while yielded)."""
        if self.yielded:
            return
        if self.gravity_only:
            rt.command[:] = self.controller.gravity_compensation(rt.api.q, rt.api.v, self.damping)
        else:
            rt.command[:] = self.controller.step(rt.api.q, rt.api.v)
