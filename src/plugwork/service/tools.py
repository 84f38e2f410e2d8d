"""The tools desk: a chain's end effector told to open, close or go to a width, and watched
until its fingers stop, to say whether they hold something. The command goes to the tool's
own unit through the backend (its process data on a bus: the catalog's `actuation`), never
through the arm's controller; a tool acts in any mode but a fault."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from .modes import Mode, Refused
from .tips import chain_tip

if TYPE_CHECKING:
    from ..model.bodies import Chain
    from .host import Door

#: how long past its full stroke's travel a tool may take to stop (s)
SETTLE_MARGIN_S = 1.0


def tool_of(chain: "Chain") -> str:
    """How a chain's end effector is named in answers: its kind and unit."""
    return f"the {chain.tool_kind or 'end effector'} on {chain.tip} (unit {chain.tool_serial})"


class ToolDesk:
    """The tools of the robot's chains."""

    def __init__(self, door: "Door") -> None:
        self.door = door

    def act(self, frame: str | None, command: str | float) -> dict:
        """Open, close, or go to a width (m); the answer once the fingers have stopped: where
        they stand and whether they hold something."""
        robot = self.door.rt.robot
        tip = chain_tip(robot, frame)
        chain = next(c for c in robot.chains if c.tip == tip)
        a = chain.actuation
        if a is None:
            raise Refused(f"{tip}: its {chain.tool_kind or 'chain end'} does not act (its catalog entry declares no "
                          "actuation)", 409)
        if command in ("open", "close"):
            width = a.stroke if command == "open" else 0.0
        elif isinstance(command, str):
            raise Refused(f"command: {command!r} is neither open, close nor a width in metres", 422)
        elif a.command == "open_close":
            raise Refused(f"command: {tool_of(chain)} only opens and closes (its catalog entry: command open_close)", 422)
        elif not 0.0 <= command <= a.stroke:
            raise Refused(f"command: a width within 0..{a.stroke:g} m for {tool_of(chain)}", 422)
        else:
            width = float(command)
        if self.door.mode == Mode.FAULT:
            raise Refused(f"the robot is {Mode.FAULT}: {tool_of(chain)} takes no command until it is held again")
        version = self.door.state.model_version

        def fn(rt):
            actuate = getattr(rt.backend, "actuate", None)
            if actuate is None:
                raise Refused(f"{tool_of(chain)} takes its command in its process data (0x{a.output.object:04X}:"
                              f"{a.output.subindex}); the {type(rt.backend).__name__} backend does not write tool "
                              "outputs yet", 501)
            actuate(chain.tool_serial, width)
        self.door.call(fn)
        reading = self._settled(tip, version, width, a.stroke / a.speed / 2 + SETTLE_MARGIN_S)
        said = (f"holding something {reading['width'] * 1e3:.1f} mm wide" if reading["holding"]
                else f"at {reading['width'] * 1e3:.1f} mm" + (", still moving" if reading["moving"] else ""))
        self.door.call(lambda rt: self.door.event(
            "tool", f"tool {tip}: {command if isinstance(command, str) else f'{width * 1e3:.1f} mm'}, {said}",
            frame=tip, **reading))
        return {"frame": tip, "kind": chain.tool_kind, "serial": chain.tool_serial, **reading}

    def _settled(self, tip: str, version: int, width: float, timeout: float) -> dict:
        """The tool's reading once its fingers stop (or when `timeout` is up, still moving)."""
        end = time.monotonic() + timeout
        while True:
            s = self.door.state
            if s.model_version != version:
                raise Refused(f"{tip}: the robot was remodelled while its tool moved", 409)
            reading = (s.tools or {}).get(tip)
            if reading is None:
                raise Refused(f"{tip}: its tool reports nothing", 503)
            if not reading["moving"] and reading["command"] == width or time.monotonic() > end:
                return reading
            time.sleep(0.02)
