"""The recorder as a runtime plugin: every cycle (held or not), every model, every change."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..runtime.plugins import Plugin
from .recorder import Recorder, RecordingSummary, dumps_event

if TYPE_CHECKING:
    from ..drawing.plugins import DrawPlugin
    from ..runtime import Runtime


#: cycles between two looks at what changes seldom (a reconfiguration, a drawing begun or ended)
LOOK_EVERY = 50


class RecordPlugin(Plugin):
    """Hands the loop's cycles to a recorder; the runtime's reconfigurations and holds go to
    /plugwork/events. `draw`: the drawing whose reference and tip are recorded."""

    def __init__(self, recorder: Recorder, draw: "DrawPlugin | None" = None) -> None:
        self.recorder = recorder
        self.draw = draw
        self._robot = None
        self._seen = 0
        self._holding = False
        self._drawing = False
        self._left = 0  # cycles until the next look at reconfigurations and drawings

    def start(self, rt: "Runtime") -> None:
        """The first model; a loop paced to the wall clock never waits for the writer."""
        self.recorder.lossless = not rt.realtime
        self._model(rt)

    def reshape(self, rt: "Runtime") -> None:
        """A new model (a resume after a fault keeps the one recorded)."""
        if rt.robot is not self._robot:
            self._model(rt)

    def observe(self, rt: "Runtime", t: float) -> None:
        """This cycle; a hold or a release as it happens; reconfigurations and drawings every
        LOOK_EVERY cycles (each stamped with its own time)."""
        holding = rt.holding
        self.recorder.cycle(t, rt.joint_io, None if holding or self.draw is None else self.draw.pen_now)
        if holding is not self._holding:
            self._holding = holding
            kind, said = ("held", f"held: {rt.hold_reason}") if holding else ("released", "released: the plugins run")
            self.recorder.event(t, dumps_event(kind, said, reason=rt.hold_reason))
        self._left -= 1
        if self._left <= 0:
            self._left = LOOK_EVERY
            self._look(rt, t)

    def _look(self, rt: "Runtime", t: float) -> None:
        if len(rt.reconfigurations) != self._seen:
            self._changes(rt)
        draw = self.draw
        if draw is not None and draw.active != self._drawing:
            self._drawing = draw.active
            kind = "drawing_started" if self._drawing else "drawing_ended"
            self.recorder.event(draw.start if self._drawing else t,
                                dumps_event(kind, f"{kind.replace('_', ' ')} on {draw.frame}", frame=draw.frame))

    @property
    def summary(self) -> RecordingSummary | None:
        """What the recording holds, once stopped (None before)."""
        return self.recorder.summary

    def stop(self, rt: "Runtime") -> None:
        """Write what is queued and close the file."""
        self._changes(rt)
        self.recorder.close()

    def _model(self, rt: "Runtime") -> None:
        self._robot = rt.robot
        self.recorder.robot(rt.time, rt.robot, self.draw.frame if self.draw is not None else None)
        self._changes(rt)

    def _changes(self, rt: "Runtime") -> None:
        for rec in rt.reconfigurations[self._seen:]:
            kind = ("resumed" if rec.resumed else "started" if not rec.dof_before else "reconfigured") if rec.ok else "refused"
            said = (f"{kind}: {rec.dof_before} -> {rec.dof_after} DOF" + (f" ({rec.change})" if rec.change else "")
                    + ("" if rec.ok else f": {rec.reason}"))
            self.recorder.event(rec.time, dumps_event(kind, said, dof_before=rec.dof_before, dof_after=rec.dof_after,
                                                      phases_ms=rec.phases_ms, change=rec.change, reason=rec.reason))
        self._seen = len(rt.reconfigurations)


def recording(path: Path | None, *, draw: "DrawPlugin | None" = None,
              live: tuple[str, int] | None = None) -> RecordPlugin | None:
    """The plugin that records to `path` and shows the run live in Foxglove on `live`
    (host, port); None when neither is asked for."""
    if path is None and live is None:
        return None
    return RecordPlugin(Recorder(path, live=live), draw=draw)
