"""Drawings the application plans and runs: a job per request, what the API shows of it,
and the drawing desk that keeps, runs and watches them.

Planning is a pure function of where the tip is (`DrawStart`) and the robot's model
(`plan_job`): it takes the interpreter for about half a second (a reach check along the
whole drawing), so a service whose loop runs in its own process plans in its own process
and hands the loop the planned job (`DrawingDesk.keep`, `DrawingDesk.start`)."""

from __future__ import annotations

import tempfile
import uuid
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..drawing import DrawPlugin, Sheet, Unreachable, check_reach, fit, load_drawing, plan_drawing
from ..drawing.plan import Timeline
from ..drawing.shapes import Strokes, from_svg
from ..errors import PlugworkError
from .modes import Mode, Refused
from .tips import chain_tip

if TYPE_CHECKING:
    from ..model import RobotModel
    from ..runtime import Runtime
    from .host import Door

#: a drawing starts where it was planned: the tip may have moved this much since (m)
REPLAN_TOLERANCE = 0.002
#: planned drawings kept (the oldest go first)
KEPT = 20


@dataclass
class DrawingJob:
    """A drawing planned on the sheet: its timeline, reachability, and progress once running."""

    id: str
    strokes_on_sheet: Strokes
    sheet: Sheet
    timeline: Timeline
    reachable: bool
    reason: str
    version: int
    frame: str  # the tip that draws it
    state: str = "planned"
    started: float = 0.0
    actual: np.ndarray | None = field(default=None, repr=False)


def job_errors(job: DrawingJob) -> dict:
    """Max and RMS x-y error on the sheet so far (None before the pen touched it)."""
    if job.actual is None:
        return {"max_xy_error_mm": None, "rms_xy_error_mm": None}
    mask = job.timeline.pen_down & ~np.isnan(job.actual[:, 0])
    if not mask.any():
        return {"max_xy_error_mm": None, "rms_xy_error_mm": None}
    err = np.linalg.norm(job.sheet.to_sheet(job.actual[mask]) - job.sheet.to_sheet(job.timeline.position[mask]), axis=1)
    return {"max_xy_error_mm": float(err.max() * 1e3), "rms_xy_error_mm": float(np.sqrt(np.mean(err**2)) * 1e3)}


def sheet_json(sheet: Sheet) -> dict:
    """A sheet as plain data."""
    return {"origin": sheet.origin.tolist(), "x": sheet.x.tolist(), "y": sheet.y.tolist(), "z": sheet.z.tolist(),
            "width": sheet.width, "height": sheet.height}


def svg_strokes(text: str) -> Strokes:
    """An uploaded SVG's strokes, read by the same reader (and bounds) as a file."""
    with tempfile.NamedTemporaryFile("w", suffix=".svg", delete=True) as fh:
        fh.write(text)
        fh.flush()
        return from_svg(fh.name)


def shrink(placed: Strokes, sheet: Sheet, size: float) -> Strokes:
    """A drawing fitted to the sheet, made at most `size` metres across, still centred."""
    allp = np.vstack(placed)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    scale = min(1.0, size / float(np.max(hi - lo)))
    centre = np.array([sheet.width, sheet.height]) / 2
    return [(s - (lo + hi) / 2) * scale + centre for s in placed]


def on_sheet(job: DrawingJob, most: int = 2000) -> tuple[list, list]:
    """Reference and actual tip on the sheet, at most `most` points, [None, None] pen up."""
    tl = job.timeline
    step = max(1, len(tl.position) // most)
    idx = np.arange(0, len(tl.position), step)
    down = tl.pen_down[idx]
    ref = job.sheet.to_sheet(tl.position[idx])
    ref = np.where(down[:, None], ref, np.nan)
    act = np.full_like(ref, np.nan)
    if job.actual is not None:
        a = job.actual[idx]
        ok = down & ~np.isnan(a[:, 0])
        act[ok] = job.sheet.to_sheet(a[ok])
    clean = lambda xy: [[None, None] if np.isnan(p[0]) else [float(p[0]), float(p[1])] for p in xy]  # noqa: E731
    return clean(ref), clean(act)


@dataclass(frozen=True)
class DrawStart:
    """What a drawing is planned from: the taught sheet, the tip's pose and the joints now,
    and the robot they are of (its model version, the loop's period, the pen's frame)."""

    sheet: Sheet
    pose: np.ndarray  # 4x4, base frame
    q: np.ndarray
    period: float
    version: int
    frame: str


def check_source(shape: str | None, svg: str | None) -> None:
    """A drawing is a built-in shape or an uploaded SVG, not both."""
    if (shape is None) == (svg is None):
        raise Refused("give either shape or svg", 422)


def placed_drawing(shape: str | None, svg: str | None, size_mm: float | None, sheet: Sheet) -> Strokes:
    """A built-in shape or an uploaded SVG, fitted to the sheet (and made at most `size_mm` across)."""
    try:
        strokes = load_drawing(shape) if shape else svg_strokes(svg)
    except PlugworkError as e:
        raise Refused(f"{'shape' if shape else 'svg'}: {e}", 422) from None
    placed = fit(strokes, sheet)
    return placed if size_mm is None else shrink(placed, sheet, size_mm / 1e3)


def plan_job(robot: "RobotModel", start: DrawStart, placed: Strokes, sheet: Sheet, job_id: str) -> DrawingJob:
    """A drawing's timeline from where the tip is, and whether the robot reaches all of it."""
    timeline = plan_drawing(sheet, placed, start.pose, start.period)
    reachable, reason = True, ""
    try:
        check_reach(robot, start.frame, timeline, start.q, sheet)
    except Unreachable as e:
        reachable, reason = False, str(e)
    return DrawingJob(job_id, placed, sheet, timeline, reachable, reason, start.version, start.frame)


def plan_and_keep(desk, robot_of: Callable[[int], "RobotModel"], shape: str | None, svg: str | None,
                  size_mm: float | None, frame: str | None = None) -> dict:
    """Plan a drawing on a tip's sheet from where that tip is now with the robot
    `robot_of(model version)`, and have `desk` (the drawing desk, or the door to it in the
    loop's process) keep it."""
    check_source(shape, svg)
    start = desk.draw_start(frame)
    placed = placed_drawing(shape, svg, size_mm, start.sheet)
    return desk.keep(plan_job(robot_of(start.version), start, placed, start.sheet, uuid.uuid4().hex[:12]))


def plan_and_start(desk, robot_of: Callable[[int], "RobotModel"], job_id: str) -> dict:
    """Plan a kept drawing again from where the tip is now, and have `desk` start it."""
    strokes, sheet, frame = desk.to_run(job_id)
    start = desk.draw_start(frame)
    return desk.start(plan_job(robot_of(start.version), start, strokes, sheet, job_id))


class DrawingDesk:
    """Drawing: jobs planned on a tip's taught sheet (`sheet(tip)` gives it), the one that
    runs, and what ends it (done, aborted, or a change of mode)."""

    def __init__(self, door: "Door", plugin: DrawPlugin, sheet: Callable[[str], Sheet | None]) -> None:
        self.door, self.plugin, self._sheet = door, plugin, sheet
        self.jobs: dict[str, DrawingJob] = {}
        self._running: DrawingJob | None = None

    def now(self, time: float) -> tuple[str, float] | None:
        """The running drawing's id and how far it is at `time` (0..1), for the published state."""
        job = self._running
        if job is None:
            return None
        return job.id, min(1.0, (time - job.started) / job.timeline.duration)

    def plan(self, shape: str | None, svg: str | None, size_mm: float | None, frame: str | None = None) -> dict:
        """Plan a drawing on a tip's taught sheet from where that tip is now, and check that
        the current robot reaches all of it (off the loop: nothing moves)."""
        return plan_and_keep(self, lambda version: self.door.rt.robot, shape, svg, size_mm, frame)

    def run(self, job_id: str) -> dict:
        """Draw a planned drawing, planned again from where the tip is now."""
        return plan_and_start(self, lambda version: self.door.rt.robot, job_id)

    def draw_start(self, frame: str | None = None) -> DrawStart:
        """Where a drawing with a tip would start now, on the sheet taught with it."""
        frame = chain_tip(self.door.rt.robot, frame)
        sheet = self._sheet(frame)
        if sheet is None:
            raise Refused(f"no sheet for {frame}: teach three points (origin, +x, +y) with it and make a sheet first", 409)
        state = self.door.state
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = state.tips[frame][1], state.tips[frame][0]
        return DrawStart(sheet, pose, state.q.copy(), self.door.rt.period, state.model_version, frame)

    def keep(self, job: DrawingJob) -> dict:
        """Keep a planned drawing (the oldest go beyond KEPT); what the API shows of it."""
        self.jobs[job.id] = job
        while len(self.jobs) > KEPT:
            self.jobs.pop(next(iter(self.jobs)))
        return {"id": job.id, "frame": job.frame, "preview": [s.tolist() for s in job.strokes_on_sheet],
                "reachable": job.reachable, "reason": job.reason, "duration_s": job.timeline.duration}

    def to_run(self, job_id: str) -> tuple[Strokes, Sheet, str]:
        """A planned drawing's strokes, sheet and tip, to plan it again from where the tip
        is, if the robot runs."""
        job = self._job(job_id)
        self.door.require(Mode.RUNNING)
        return job.strokes_on_sheet, job.sheet, job.frame

    def start(self, fresh: DrawingJob) -> dict:
        """Start drawing `fresh`, planned again a moment ago, if the robot is the one it was
        planned for and still where it was then."""
        self._job(fresh.id)
        if not fresh.reachable:
            raise Refused(fresh.reason, 422)
        start, frame = fresh.timeline.position[0].copy(), fresh.frame

        def fn(rt):
            self.door.require(Mode.RUNNING)
            if rt.version != fresh.version:
                raise Refused("the robot changed since the drawing was planned; plan it again")
            if np.linalg.norm(self.door.state.tips[frame][0] - start) > REPLAN_TOLERANCE:
                raise Refused("the robot moved since the drawing was planned; run it again")
            self.door.enter(Mode.DRAWING)
            self.plugin.begin(rt, fresh.timeline, frame)
            fresh.state, fresh.started = "running", rt.time
            fresh.actual = self.plugin.actual
            self.jobs[fresh.id] = self._running = fresh
            self.door.event("drawing", f"mode: running → drawing ({fresh.timeline.duration:.1f} s of drawing with {frame})",
                            id=fresh.id, frame=frame,
                            duration_s=fresh.timeline.duration, **{"from": Mode.RUNNING, "to": Mode.DRAWING})
            return {"id": fresh.id, "state": fresh.state, "duration_s": fresh.timeline.duration}
        return self.door.call(fn)

    def progress(self, job_id: str) -> dict:
        """A drawing's progress."""
        job = self._job(job_id)
        done = 0.0
        if job.state == "running":
            done = min(1.0, (self.door.rt.time - job.started) / job.timeline.duration)
        elif job.state == "done":
            done = 1.0
        ref, act = on_sheet(job)
        return {"id": job.id, "frame": job.frame, "state": job.state, "progress": done, "reference": ref, "actual": act,
                "reason": job.reason if not job.reachable else "", **job_errors(job)}

    def _job(self, job_id: str) -> DrawingJob:
        job = self.jobs.get(job_id)
        if job is None:
            raise Refused(f"no drawing {job_id!r}", 404)
        return job

    # the loop's hooks -------------------------------------------------------------------------
    def observe(self, rt: "Runtime") -> None:
        """A running drawing that finished, or that the plugin aborted."""
        job = self._running
        if job is None or self.door.mode != Mode.DRAWING:
            return
        if self.plugin.aborted:
            self.door.enter(Mode.HELD, self.plugin.aborted)
            self.door.event("refused", f"drawing aborted: {self.plugin.aborted}; mode: drawing → held",
                            reason=self.plugin.aborted)
        elif self.plugin.done:
            job.state, self._running = "done", None
            self.door.enter(Mode.RUNNING)
            e = job_errors(job)
            said = ("the pen never touched the sheet" if e["max_xy_error_mm"] is None else
                    f"x-y error max {e['max_xy_error_mm']:.2f} mm, RMS {e['rms_xy_error_mm']:.2f} mm")
            self.door.event("drawing_done", f"drawing done: {said}; mode: drawing → running", id=job.id, **e)

    def on_mode(self, rt: "Runtime", before: Mode, after: Mode) -> None:
        """Leaving drawing stops the plugin; a drawing still running is aborted."""
        if before == Mode.DRAWING and after != Mode.DRAWING:
            self.plugin.timeline = None
            if self._running is not None:
                self._running.state, self._running = "aborted", None
