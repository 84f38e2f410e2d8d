"""The teaching desk: points recorded while a hand guides a tip, and the sheet they make.

Each chain's tip is taught on its own: a robot with two arms has a sheet for each."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..drawing import Sheet, TeachPlugin
from ..errors import PlugworkError
from .drawings import sheet_json
from .modes import Mode, Refused
from .tips import chain_tip

if TYPE_CHECKING:
    from ..runtime import Runtime
    from .host import Door


class TeachingDesk:
    """Teaching: the teach plugin's points, and the sheet taught with each tip (kept across
    reconfigurations, with the robot that taught it). `frame` None means the first chain's tip."""

    def __init__(self, door: "Door", plugin: TeachPlugin) -> None:
        self.door, self.plugin = door, plugin
        self.sheets: dict[str, tuple[Sheet, dict]] = {}  # tip -> (sheet, the robot that taught it)

    def tip(self, frame: str | None) -> str:
        """The tip a request means, refused unless a chain of the robot ends there."""
        return chain_tip(self.door.rt.robot, frame)

    def sheet(self, frame: str | None = None) -> Sheet | None:
        """The sheet taught with a tip, if there is one."""
        kept = self.sheets.get(self.tip(frame))
        return None if kept is None else kept[0]

    def record(self, frame: str | None = None) -> dict:
        """Record where a tip is now."""
        frame = self.tip(frame)

        def fn(rt):
            self.door.require(Mode.TEACHING)
            p = self.plugin.record(rt, frame)
            n = len(self.plugin.points_of(frame))
            self.door.event("recorded", f"point {n} of {frame} recorded at {_mm(p)} (base frame)", frame=frame,
                            position=p.tolist(), count=n)
            return {"position": p.tolist()}
        return self.door.call(fn)

    def taught(self, frame: str | None = None) -> dict:
        """What a tip taught: its recorded points, each with the robot that taught it, and its sheet."""
        frame = self.tip(frame)
        points = [{"position": p.position.tolist(), "model_version": p.model_version, "dof": p.dof}
                  for p in self.plugin.points_of(frame)]
        return {"frame": frame, "points": points, "sheet": self.sheet_out(frame)}

    def undo_point(self, frame: str | None = None) -> dict:
        """Forget the last point recorded with a tip."""
        frame = self.tip(frame)

        def fn(rt):
            try:
                p = self.plugin.undo(frame)
            except PlugworkError as e:
                raise Refused(str(e), 409) from None
            n = len(self.plugin.points_of(frame))
            self.door.event("recorded", f"point {n + 1} of {frame} at {_mm(p.position)} undone; {n} left", frame=frame,
                            count=n)
            return {"position": p.position.tolist()}
        return self.door.call(fn)

    def make_sheet(self, frame: str | None = None) -> dict:
        """Make a tip's sheet of the three points last recorded with it; its description."""
        frame = self.tip(frame)

        def fn(rt):
            sheet = self.plugin.sheet(frame)
            last = self.plugin.points_of(frame)[-1]
            self.sheets[frame] = (sheet, {"model_version": last.model_version, "dof": last.dof})
            tilt = float(np.degrees(np.arccos(np.clip(sheet.z[2], -1.0, 1.0))))
            self.door.event("sheet", f"sheet of {frame} made: {1e3 * sheet.width:.0f} × {1e3 * sheet.height:.0f} mm at "
                            f"{_mm(sheet.origin)}, tilted {tilt:.1f}° from the table, taught with the {last.dof}-DOF "
                            "robot; the previous drawing's verdict no longer holds", frame=frame, **self.sheet_out(frame))
            return self.sheet_out(frame)
        return self.door.call(fn)

    def sheet_out(self, frame: str | None = None) -> dict | None:
        """A tip's taught sheet as plain data, with the robot that taught it."""
        kept = self.sheets.get(self.tip(frame))
        return None if kept is None else {**sheet_json(kept[0]), "taught_with": kept[1]}

    def clear_points(self, frame: str | None = None) -> None:
        """Forget the points recorded with a tip."""
        frame = self.tip(frame)

        def fn(rt):
            n = len(self.plugin.points_of(frame))
            self.plugin.clear(frame)
            self.door.event("recorded", f"{n} recorded point(s) of {frame} cleared", frame=frame, count=0)
        self.door.call(fn)

    # the loop's hooks -------------------------------------------------------------------------
    def observe(self, rt: "Runtime") -> None:
        """Nothing to watch per cycle: the plugin records when asked."""

    def on_mode(self, rt: "Runtime", before: Mode, after: Mode) -> None:
        """Teaching starts the plugin (gravity compensation, light damping); leaving it stops it."""
        if after == Mode.TEACHING:
            self.plugin.begin(rt)
        elif before == Mode.TEACHING:
            self.plugin.active = False


def _mm(p) -> str:
    return "(" + ", ".join(f"{1e3 * x:.1f}" for x in p) + ") mm"
