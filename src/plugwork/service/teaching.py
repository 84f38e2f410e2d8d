"""The teaching desk: points recorded while a hand guides the tip, and the sheet they make."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..drawing import Sheet, TeachPlugin
from ..errors import PlugworkError
from .drawings import sheet_json
from .modes import Mode, Refused

if TYPE_CHECKING:
    from ..runtime import Runtime
    from .host import Door


class TeachingDesk:
    """Teaching: the teach plugin's points, and the sheet taught with them (kept across
    reconfigurations, with the robot that taught it)."""

    def __init__(self, door: "Door", plugin: TeachPlugin) -> None:
        self.door, self.plugin = door, plugin
        self.sheet: Sheet | None = None
        self.sheet_taught: dict | None = None  # the robot that taught the sheet (model version, DOF)

    def record(self) -> dict:
        """Record where the tip is now."""
        def fn(rt):
            self.door.require(Mode.TEACHING)
            p = self.plugin.record(rt)
            n = len(self.plugin.points)
            self.door.event("recorded", f"point {n} recorded at {_mm(p)} (base frame)", position=p.tolist(), count=n)
            return {"position": p.tolist()}
        return self.door.call(fn)

    def points(self) -> list[dict]:
        """The recorded points, each with the robot that taught it."""
        return [{"position": p.position.tolist(), "model_version": p.model_version, "dof": p.dof}
                for p in list(self.plugin.points)]

    def undo_point(self) -> dict:
        """Forget the last recorded point."""
        def fn(rt):
            try:
                p = self.plugin.undo()
            except PlugworkError as e:
                raise Refused(str(e), 409) from None
            n = len(self.plugin.points)
            self.door.event("recorded", f"point {n + 1} at {_mm(p.position)} undone; {n} left", count=n)
            return {"position": p.position.tolist()}
        return self.door.call(fn)

    def make_sheet(self) -> dict:
        """Make the sheet of the three recorded points; its description."""
        def fn(rt):
            sheet = self.plugin.sheet()
            self.sheet = sheet
            last = self.plugin.points[-1]
            self.sheet_taught = {"model_version": last.model_version, "dof": last.dof}
            tilt = float(np.degrees(np.arccos(np.clip(sheet.z[2], -1.0, 1.0))))
            self.door.event("sheet", f"sheet made: {1e3 * sheet.width:.0f} × {1e3 * sheet.height:.0f} mm at "
                            f"{_mm(sheet.origin)}, tilted {tilt:.1f}° from the table, taught with the {last.dof}-DOF "
                            "robot; the previous drawing's verdict no longer holds", **self.sheet_out())
            return self.sheet_out()
        return self.door.call(fn)

    def sheet_out(self) -> dict | None:
        """The taught sheet as plain data, with the robot that taught it."""
        return None if self.sheet is None else {**sheet_json(self.sheet), "taught_with": self.sheet_taught}

    def clear_points(self) -> None:
        """Forget the recorded points."""
        def fn(rt):
            n = len(self.plugin.points)
            self.plugin.clear()
            self.door.event("recorded", f"{n} recorded point(s) cleared", count=0)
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
