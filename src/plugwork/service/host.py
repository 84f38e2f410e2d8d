"""The robot host: the runtime's loop in its own thread, and the one door into it.

The loop thread owns the robot: it alone touches the runtime, the controller and the
backend. Everything else hands it a command (a function of the runtime) that it runs at
the start of a cycle, so mode changes and references take effect at a cycle boundary and
a refused request leaves the robot as it was. After every cycle it publishes one immutable
snapshot of the state; readers take the newest one at their own pace and the loop never
waits for them. A bus change is modelled in a worker while the loop holds the robot.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import uuid
from collections import deque
from concurrent.futures import Future
from itertools import islice
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pinocchio as pin

from ..bus.virtual import mounts_of
from ..catalog import Catalog, LiveCatalog
from ..control import PAPER_STACK, StackSpec
from ..control.controller import warm_up
from ..drawing import DrawPlugin, Sheet, TeachPlugin, Unreachable, check_reach, fit, load_drawing, plan_drawing
from ..drawing.shapes import Strokes
from ..errors import PlugworkError
from ..model.ik import check_line
from ..model.naming import name_modules
from ..record import dumps_event, recording
from ..runtime import ControllerPlugin, Runtime
from ..runtime.priority import realtime_thread
from ..spatial import swing, transform
from ..topology import incidence_matrix
from .designs import DesignDesk
from .drawings import DrawingJob, job_errors, on_sheet, sheet_json, shrink, svg_strokes
from .modes import Refused, check_transition
from .motion import MotionPlugin, MoveWatch, cartesian_move_duration, joint_move_duration

log = logging.getLogger("plugwork.service")

#: bounds of what a client may ask (the catalog's limits bound the rest)
MAX_LINEAR_STIFFNESS, MAX_ANGULAR_STIFFNESS = 5000.0, 100.0
MAX_HAND_FORCE = 100.0  # N
#: a drawing starts where it was planned: the tip may have moved this much since (m)
REPLAN_TOLERANCE = 0.002


@dataclass(frozen=True)
class Published:
    """One cycle's state, as the loop saw it (never mutated after publication)."""

    time: float
    mode: str
    reason: str
    model_version: int
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tips: dict[str, tuple[np.ndarray, np.ndarray]]  # frame -> (position, rotation)
    controller: tuple[str, str, int]
    stiffness: tuple[float, ...]
    damping_ratio: float
    cycles: int
    overruns: int
    period_us_p99: float
    drawing: str | None
    dc_sync_error_ns: int | None = None  # a bus with distributed clocks: the largest system-time difference


class RobotHost:
    """The robot behind the service: the runtime in its loop thread, one door for commands, and the state it publishes."""

    def __init__(self, backend, catalog: Catalog, *, rig=None, out: Path | None = None,
                 mounts: dict[int, float] | None = None, rate_hz: float = 1000.0, watch_hz: float = 5.0,
                 stack: StackSpec = PAPER_STACK, name: str = "plugwork", store: Path | str | None = None,
                 record: Path | None = None, foxglove: tuple[str, int] | None = None) -> None:
        """`store`: the module store whose identified parameters the models use and where the
        units' history is kept; `record`: the run as an MCAP file, the service's events with it;
        `foxglove`: the same live, on a Foxglove WebSocket server at (host, port)."""
        self.control = ControllerPlugin(stack)
        self.teach = TeachPlugin(self.control)
        self.draw = DrawPlugin(self.control)
        self.motion = MotionPlugin(self.control)
        plugins = [self.teach, self.draw, self.motion, self.control]
        module_store = None
        if store is not None:
            from ..runtime import HistoryPlugin
            from ..store import ModuleStore

            module_store = ModuleStore(store)
            plugins.append(HistoryPlugin(module_store))
        self.recording = recording(record, draw=self.draw, live=foxglove)
        if self.recording is not None:
            plugins.append(self.recording)
        self.rt = Runtime(backend, LiveCatalog.following(catalog), plugins, rate_hz=rate_hz,
                          watch_hz=watch_hz, out=out, mounts=mounts, name=name, realtime=True,
                          rebuild_in_worker=True, spin_s=1e-4, store=module_store)
        self.catalog = catalog
        self.rig = rig
        self.mode, self.reason = "held", ""
        self.sheet: Sheet | None = None
        self.drawings: dict[str, DrawingJob] = {}
        self.events: deque = deque(maxlen=2000)
        self.sheet_taught: dict | None = None  # the robot that taught the sheet (model version, DOF)
        self.designs = DesignDesk(catalog, lambda **data: self.submit(lambda rt: self._event("design", _design_message(data), **data)))
        self._seq = 0
        self._commands: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.state: Published | None = None
        self._version = 0
        self._drawing: DrawingJob | None = None
        self._p99 = 0.0
        self._files: dict[str, str] = {}  # the current version's files made so far ("": the version)
        self._described: tuple[int, dict] | None = None
        self._watch: MoveWatch | None = None

    # life cycle ---------------------------------------------------------------------------------
    def start(self) -> "RobotHost":
        """Discover, start the plugins held, and run the loop thread."""
        warm_up()
        self.rt.start()
        self._enter("held", "")
        self._version = self.rt.version
        self._bind_tips()
        self._publish()
        self._event("started", f"started: the {self.rt.robot.dof}-DOF robot, model version {self.rt.version}, held",
                    dof=self.rt.robot.dof, model_version=self.rt.version)
        self._thread = threading.Thread(target=self._loop, name="plugwork-loop", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Hold the robot, then stop the loop (and the rebuild worker)."""
        if self._thread is None:
            return
        try:
            self.call(lambda rt: self._enter("held", "stopping"), timeout=2.0)
        except Exception:  # the loop may already be gone; stopping must still finish
            pass
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._thread = None
        self.rt.stop()

    @property
    def running(self) -> bool:
        """Whether the loop thread runs."""
        return self._thread is not None and self._thread.is_alive()

    # the one door -------------------------------------------------------------------------------
    def submit(self, fn: Callable[[Runtime], Any]) -> Future:
        """Run `fn(runtime)` in the loop thread at the start of the next cycle; its answer is
        given once that cycle's state is published, so a read after the answer sees it."""
        future: Future = Future()
        if not self.running:
            future.set_exception(Refused("the robot's loop is not running", 503))
        else:
            self._commands.put((fn, future))
        return future

    def call(self, fn: Callable[[Runtime], Any], timeout: float = 5.0):
        """Run `fn(runtime)` in the loop thread and wait for its result."""
        return self.submit(fn).result(timeout)

    # the loop -------------------------------------------------------------------------------------
    def _loop(self) -> None:
        rt = self.rt
        self.realtime_priority = realtime_thread()
        while not self._stop.is_set():
            answers = self._drain()
            n, holding = len(rt.reconfigurations), rt.holding
            try:
                rt.cycle()
            except Exception as e:  # a defect: hold the robot, say so, keep the loop alive
                log.exception("cycle failed")
                self._enter("fault", f"internal error in the loop: {type(e).__name__}: {e}")
                self._event("fault", f"fault: {self.reason}", reason=self.reason)
                _answer(answers)
                time.sleep(rt.period)
                continue
            self._observe(n, holding)
            self._publish()
            _answer(answers)

    def _drain(self) -> list[tuple[Future, bool, Any]]:
        """Run the waiting commands; their answers, to be given after the cycle's publish."""
        answers = []
        while True:
            try:
                fn, future = self._commands.get_nowait()
            except queue.Empty:
                return answers
            if not future.set_running_or_notify_cancel():
                continue
            try:
                answers.append((future, True, fn(self.rt)))
            except BaseException as e:
                answers.append((future, False, e))

    def _observe(self, n_before: int, was_holding: bool) -> None:
        rt = self.rt
        if rt.holding and not was_holding:
            before = self.mode
            self._enter("held", rt.hold_reason)
            self._event("held", f"mode: {before} → held, by the runtime: {rt.hold_reason}", reason=rt.hold_reason,
                        **{"from": before, "to": "held"})
        for rec in rt.reconfigurations[n_before:]:
            if rec.ok:
                self._version = rt.version
                self._bind_tips()
                self._enter("held", "")
                self._event("reconfigured", f"reconfigured: {rec.dof_before} → {rec.dof_after} DOF, model version "
                            f"{rt.version}, in {rec.phases_ms['total']:.1f} ms; held (taught points and the sheet are kept)",
                            dof=rec.dof_after, dof_before=rec.dof_before, model_version=rt.version,
                            phases_ms=rec.phases_ms, folder=str(rec.folder) if rec.folder else None)
            else:
                self._enter("fault", rec.reason)
                self._event("fault", f"fault: {rec.reason}", reason=rec.reason)
        job = self._drawing
        if job is not None and self.mode == "drawing":
            if self.draw.aborted:
                job.state = "aborted"
                self._drawing = None
                self._enter("held", self.draw.aborted)
                self._event("refused", f"drawing aborted: {self.draw.aborted}; mode: drawing → held",
                            reason=self.draw.aborted)
            elif self.draw.done:
                job.state = "done"
                self._drawing = None
                self.mode, self.reason = "running", ""
                e = job_errors(job)
                said = ("the pen never touched the sheet" if e["max_xy_error_mm"] is None else
                        f"x-y error max {e['max_xy_error_mm']:.2f} mm, RMS {e['rms_xy_error_mm']:.2f} mm")
                self._event("drawing_done", f"drawing done: {said}; mode: drawing → running", id=job.id, **e)
        watch = self._watch
        if watch is not None and self.state is not None and not self.motion.moving:
            tip = self.state.tips.get(watch.frame) if watch.frame else None
            arrival = watch.report(rt.time, rt.api.q, rt.api.v, tip, self.motion.spent)
            if arrival is not None:
                self._watch = None
                self._event("arrived", arrival.pop("message"), **arrival)
        if rt.stats.cycles % 250 == 0 and rt.stats.period_s:
            recent = np.fromiter(islice(reversed(rt.stats.period_s), 2000), float)
            self._p99 = float(np.percentile(recent, 99) * 1e6)

    def _bind_tips(self) -> None:
        robot = self.rt.robot
        self._model = robot.dynamics.model
        self._data = robot.dynamics.data  # _publish runs in the loop thread
        self._tip_ids = {c.tip: robot.dynamics.frame_id(c.tip) for c in robot.chains}

    def _publish(self) -> None:
        rt, api = self.rt, self.rt.api
        pin.framesForwardKinematics(self._model, self._data, api.q)
        tips = {name: (self._data.oMf[i].translation.copy(), self._data.oMf[i].rotation.copy())
                for name, i in self._tip_ids.items()}
        ctl = self.control.controller
        st = ctl.status
        k, z = ctl.gains()
        self.state = Published(
            rt.time, self.mode, self.reason, self._version, api.q.copy(), api.v.copy(), api.tau.copy(), tips,
            (("held" if rt.holding else "gravity") if (rt.holding or self.control.gravity_only) else st.mode,
             rt.hold_reason if rt.holding else st.reason, st.fallbacks),
            k, z, rt.stats.cycles, rt.stats.overruns, self._p99,
            self._drawing.id if self._drawing else None, getattr(rt.backend, "dc_sync_error_ns", None),
        )

    def _event(self, kind: str, message: str, **data) -> None:
        """An event for the stream: its kind, one sentence for a person (from what to what,
        and why), and its data for a script."""
        self._seq += 1
        self.events.append({"type": "event", "event": kind, "seq": self._seq, "time": self.rt.time,
                            "message": message, **data})
        if self.recording is not None:
            self.recording.recorder.event(self.rt.time, dumps_event(kind, message, **data), "/plugwork/service/events")

    def events_since(self, seq: int) -> list[dict]:
        """Events after sequence number `seq` (for the stream)."""
        return [e for e in list(self.events) if e["seq"] > seq]

    # modes (loop thread) --------------------------------------------------------------------------
    def _enter(self, mode: str, reason: str) -> None:
        rt = self.rt
        if self.mode == "drawing" and mode != "drawing":
            self.draw.timeline = None
            if self._drawing is not None:
                self._drawing.state = "aborted"
                self._drawing = None
        if self.mode == "teaching" and mode != "teaching":
            self.teach.active = False
        if self._watch is not None and mode != self.mode:
            self._watch = None
            self._event("arrived", f"move ended early: the robot went from {self.mode} to {mode}", arrived=False)
        self.motion.clear()
        if mode in ("held", "fault"):
            self.control.free(ControllerPlugin.HOLD_DAMPING)
        elif mode == "teaching":
            self.teach.begin(rt)
        elif mode == "running" and (self.control.gravity_only or self.mode != "running"):
            self.control.resume(rt)
        self.mode, self.reason = mode, reason

    def set_mode(self, mode: str) -> dict:
        """Change mode, if the state machine allows it."""
        def fn(rt):
            check_transition(self.mode, mode)
            if rt.holding:
                raise Refused(f"the robot is held by the runtime: {rt.hold_reason}")
            if mode != self.mode:
                before = self.mode
                self._enter(mode, "")
                self._event("mode", f"mode: {before} → {mode}", mode=mode, **{"from": before, "to": mode})
            return {"mode": self.mode}
        return self.call(fn)

    def _require(self, *modes: str) -> None:
        if self.mode not in modes:
            raise Refused(f"the robot is {self.mode}: this needs it {' or '.join(modes)}")

    # motions ----------------------------------------------------------------------------------------
    def set_gains(self, stiffness, damping_ratio: float) -> dict:
        """New Cartesian gains, ramped in the loop."""
        k = np.asarray(stiffness, float)
        if np.any(k < 0) or np.any(k[:3] > MAX_LINEAR_STIFFNESS) or np.any(k[3:] > MAX_ANGULAR_STIFFNESS) or not k.any():
            raise Refused(f"stiffness: each of x, y, z within 0..{MAX_LINEAR_STIFFNESS:g} N/m, roll, pitch, yaw within "
                          f"0..{MAX_ANGULAR_STIFFNESS:g} N m/rad, and one at least above 0", 422)
        current = np.asarray(self.control.controller.gains()[0])
        if (current > 0).tolist() != (k > 0).tolist():
            raise Refused("stiffness: an axis cannot be freed or bound while the robot runs (0 must stay 0, "
                          "and a held axis above 0)", 422)

        def fn(rt):
            self.motion.set_gains(rt, k, damping_ratio)
            self._event("gains", f"gains: stiffness {', '.join(f'{x:g}' for x in k)} (N/m, N m/rad), "
                        f"damping ratio {damping_ratio:g}, ramped over 0.3 s", stiffness=k.tolist(),
                        damping_ratio=damping_ratio)
            return {"stiffness": k.tolist(), "damping_ratio": damping_ratio}
        return self.call(fn)

    def move_joints(self, q: list[float] | None, home: bool, duration: float | None) -> dict:
        """Move the joints to `q` in `duration` seconds (within the limits)."""
        robot = self.rt.robot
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
        version = self.rt.version

        def fn(rt):
            self._require("running")
            if rt.version != version:
                raise Refused("the robot changed while the request was on its way; ask again")
            shortest = joint_move_duration(target - rt.api.q, vel, acc)
            if duration is not None and duration < shortest:
                raise Refused(f"duration: {duration:g} s is too short within the joint limits; at least {shortest:.2f} s", 422)
            T = duration or shortest
            self.motion.move_joints(rt, target, T)
            self._watch = MoveWatch("joint", rt.time + T, target.copy())
            return {"duration_s": T, "q": target.tolist()}
        return self.call(fn)

    def move_frame(self, frame: str, position, rpy, duration: float | None, axis=None) -> dict:
        """Move a frame to a pose in `duration` seconds, reach checked first."""
        robot = self.rt.robot
        tips = [c.tip for c in robot.chains]
        if frame not in self.control.controller.frames:
            raise Refused(f"frame: {frame!r} is not a task frame of this robot; its task frames: {', '.join(tips)}", 422)
        state = self.state
        ref = self.control.controller.reference(frame).pose.copy()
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
        try:
            check_line(robot, frame, ref[:3, 3], goal[:3, 3], goal[:3, 2] if oriented else None, q0=state.q,
                       start_axis=ref[:3, 2])
        except PlugworkError as e:
            raise Refused(str(e), 422) from None
        angle = float(np.linalg.norm(pin.log3(goal[:3, :3] @ ref[:3, :3].T)))
        shortest = cartesian_move_duration(float(np.linalg.norm(goal[:3, 3] - ref[:3, 3])), angle)
        if duration is not None and duration < shortest:
            raise Refused(f"duration: {duration:g} s is too short for the speed limits; at least {shortest:.2f} s", 422)
        version = self.rt.version

        def fn(rt):
            self._require("running")
            if rt.version != version:
                raise Refused("the robot changed while the request was on its way; ask again")
            T = duration or shortest
            self.motion.move_frame(rt, frame, goal, T)
            self._watch = MoveWatch("cartesian", rt.time + T, goal[:3, 3].copy(), frame,
                                    goal[:3, 2].copy() if oriented else None)
            return {"duration_s": T}
        return self.call(fn)

    # teaching ---------------------------------------------------------------------------------------
    def record(self) -> dict:
        """Teaching: record where the tip is now."""
        def fn(rt):
            self._require("teaching")
            p = self.teach.record(rt)
            n = len(self.teach.points)
            self._event("recorded", f"point {n} recorded at {_mm(p)} (base frame)", position=p.tolist(), count=n)
            return {"position": p.tolist()}
        return self.call(fn)

    def points(self) -> list[dict]:
        """The recorded teaching points, each with the robot that taught it."""
        return [{"position": p.position.tolist(), "model_version": p.model_version, "dof": p.dof}
                for p in list(self.teach.points)]

    def undo_point(self) -> dict:
        """Forget the last recorded point."""
        def fn(rt):
            try:
                p = self.teach.undo()
            except PlugworkError as e:
                raise Refused(str(e), 409) from None
            n = len(self.teach.points)
            self._event("recorded", f"point {n + 1} at {_mm(p.position)} undone; {n} left", count=n)
            return {"position": p.position.tolist()}
        return self.call(fn)

    def make_sheet(self) -> Sheet:
        """Make the sheet of the three recorded points."""
        def fn(rt):
            try:
                sheet = self.teach.sheet()
            except PlugworkError as e:
                raise Refused(str(e), 422) from None
            self.sheet = sheet
            last = self.teach.points[-1]
            self.sheet_taught = {"model_version": last.model_version, "dof": last.dof}
            tilt = float(np.degrees(np.arccos(np.clip(sheet.z[2], -1.0, 1.0))))
            self._event("sheet", f"sheet made: {1e3 * sheet.width:.0f} × {1e3 * sheet.height:.0f} mm at "
                        f"{_mm(sheet.origin)}, tilted {tilt:.1f}° from the table, taught with the {last.dof}-DOF "
                        "robot; the previous drawing's verdict no longer holds", **self.sheet_out())
            return sheet
        return self.call(fn)

    def sheet_out(self) -> dict | None:
        """The taught sheet as plain data, with the robot that taught it."""
        return None if self.sheet is None else {**sheet_json(self.sheet), "taught_with": self.sheet_taught}

    def clear_points(self) -> None:
        """Forget the recorded points."""
        def fn(rt):
            n = len(self.teach.points)
            self.teach.clear()
            self._event("recorded", f"{n} recorded point(s) cleared", count=0)
        self.call(fn)

    # drawing ------------------------------------------------------------------------------------------
    def plan(self, shape: str | None, svg: str | None, size_mm: float | None) -> DrawingJob:
        """Plan a drawing on the taught sheet from where the tip is now, and check that the
        current robot reaches all of it (off the loop: nothing moves)."""
        if (shape is None) == (svg is None):
            raise Refused("give either shape or svg", 422)
        sheet = self.sheet
        if sheet is None:
            raise Refused("no sheet: teach three points (origin, +x, +y) and make a sheet first", 409)
        try:
            strokes = load_drawing(shape) if shape else svg_strokes(svg)
        except PlugworkError as e:
            raise Refused(f"{'shape' if shape else 'svg'}: {e}", 422) from None
        placed = fit(strokes, sheet)
        if size_mm is not None:
            placed = shrink(placed, sheet, size_mm / 1e3)
        job = self._plan_job(placed, sheet, uuid.uuid4().hex[:12])
        self.drawings[job.id] = job
        while len(self.drawings) > 20:
            self.drawings.pop(next(iter(self.drawings)))
        return job

    def _plan_job(self, placed: Strokes, sheet: Sheet, job_id: str) -> DrawingJob:
        state = self.state
        robot = self.rt.robot
        frame = self.draw.frame
        start = np.eye(4)
        start[:3, :3], start[:3, 3] = state.tips[frame][1], state.tips[frame][0]
        timeline = plan_drawing(sheet, placed, start, self.rt.period)
        reachable, reason = True, ""
        try:
            check_reach(robot, frame, timeline, state.q, sheet)
        except Unreachable as e:
            reachable, reason = False, str(e)
        return DrawingJob(job_id, placed, sheet, timeline, reachable, reason, state.model_version)

    def run_drawing(self, job_id: str) -> DrawingJob:
        """Draw a planned drawing, if the robot is the one it was planned for."""
        job = self.drawings.get(job_id)
        if job is None:
            raise Refused(f"no drawing {job_id!r}", 404)
        if self.mode != "running":
            raise Refused(f"the robot is {self.mode}: a drawing runs from running")
        fresh = self._plan_job(job.strokes_on_sheet, job.sheet, job.id)  # from where the tip is now
        if not fresh.reachable:
            raise Refused(fresh.reason, 422)
        start = fresh.timeline.position[0].copy()
        frame = self.draw.frame

        def fn(rt):
            self._require("running")
            if rt.version != fresh.version:
                raise Refused("the robot changed since the drawing was planned; plan it again")
            if np.linalg.norm(self.state.tips[frame][0] - start) > REPLAN_TOLERANCE:
                raise Refused("the robot moved since the drawing was planned; run it again")
            self.motion.clear()
            self.draw.begin(rt, fresh.timeline)
            fresh.state, fresh.started = "running", rt.time
            fresh.actual = self.draw.actual
            self.drawings[job.id] = fresh
            self._drawing = fresh
            self.mode, self.reason = "drawing", ""
            self._event("drawing", f"mode: running → drawing ({fresh.timeline.duration:.1f} s of drawing)", id=job.id,
                        duration_s=fresh.timeline.duration, **{"from": "running", "to": "drawing"})
            return fresh
        return self.call(fn)

    def progress(self, job_id: str) -> dict:
        """A drawing's progress."""
        job = self.drawings.get(job_id)
        if job is None:
            raise Refused(f"no drawing {job_id!r}", 404)
        tl = job.timeline
        done = 0.0
        if job.state == "running":
            done = min(1.0, (self.rt.time - job.started) / tl.duration)
        elif job.state == "done":
            done = 1.0
        ref, act = on_sheet(job)
        return {"id": job.id, "state": job.state, "progress": done, "reference": ref, "actual": act,
                "reason": job.reason if not job.reachable else "", **job_errors(job)}

    def set_mount(self, serial: int, omega_deg: float) -> dict:
        """Ω of a module, which no bus can see; the robot is held and remodelled."""
        serials = {m.serial: m for m in self.rt.robot.modules.modules}
        if serial not in serials:
            raise Refused(f"no module with serial {serial} on this robot; serials: {sorted(serials)}", 404)
        if serials[serial].parent is None:
            raise Refused(f"serial {serial} is the base: it has no mount rotation", 422)

        def fn(rt):
            rt.set_mount(serial, float(np.radians(omega_deg)))
            self._event("mount", f"mount: Ω of serial {serial} set to {omega_deg:g}°; the robot is held and remodelled",
                        serial=serial, omega_deg=omega_deg)
            return {"serial": serial, "omega_deg": omega_deg}
        return self.call(fn)

    # the simulated rig --------------------------------------------------------------------------------
    def rig_change(self, kind: str, label: str, module=None, parent=None, connector=None, omega_deg=0.0) -> dict:
        """Simulated rig: plug, insert or unplug a module."""
        if self.rig is None:
            raise Refused("there is no simulated rig: this robot is on a real bus", 404)
        try:
            apply = self.rig.prepare(kind, label, module, parent, connector, omega_deg)  # the costly part, here
        except PlugworkError as e:
            raise Refused(str(e), 422) from None

        def fn(rt):
            apply()
            what = {"plug": f"{module} plugged on {parent}.{connector} as '{label}'",
                    "insert": f"{module} inserted on {parent}.{connector} as '{label}', before what hung there",
                    "unplug": f"'{label}' and everything below it unplugged"}[kind]
            self._event("rig", f"rig: {what}; the bus watcher will see it", change=kind, label=label, module=module,
                        parent=parent, connector=connector)
            return {"ok": True}
        return self.call(fn)

    def build_design(self, job_id: str, rank: int) -> dict:
        """Simulated rig: become a design proposal (the runtime rediscovers it like any change,
        and is told the proposal's mount rotations, which no bus shows)."""
        if self.rig is None:
            raise Refused("there is no simulated rig: build the proposal by hand from its assembly file", 404)
        assembly = self.designs.proposal(job_id, rank, self.rig.assembly)
        apply = self.rig.prepare_assembly(assembly)
        mounts = mounts_of(assembly)  # the proposal's Ω, which no bus shows: told as a site file would

        def fn(rt):
            rt.mounts = {**rt.mounts, **mounts}
            apply()
            self._event("rig", f"rig: rebuilt as design proposal {rank} ({len(assembly.modules)} modules); the bus "
                        "watcher will see it", change="design", label=assembly.name, design=job_id, rank=rank)
            return {"ok": True, "assembly": assembly.name, "modules": len(assembly.modules)}
        return self.call(fn)

    def push(self, frame: str, force=None, target=None) -> dict:
        """A hand on the tip: a constant force, or a hand that guides it to a target (a hand
        already there takes the new target, as a drag does; the target stays above the table).
        Answers the target the hand goes to."""
        if self.rig is None:
            raise Refused("there is no simulated rig: this robot is on a real bus", 404)
        if (force is None) == (target is None):
            raise Refused("give either force or target", 422)
        f = None if force is None else np.asarray(force, float)
        if f is not None and np.linalg.norm(f) > MAX_HAND_FORCE:
            raise Refused(f"force: at most {MAX_HAND_FORCE:g} N", 422)
        if frame not in [c.tip for c in self.rt.robot.chains]:
            raise Refused(f"frame: {frame!r} is not a chain tip of this robot", 422)

        def fn(rt):
            if target is not None:
                goal = self.rig.hand(np.asarray(target, float), site=frame)
                return {"ok": True, "target": goal.tolist()}
            self.rig.push(frame, None if not f.any() else f)
            return {"ok": True, "target": None}
        return self.call(fn)

    def let_go(self, frame: str) -> dict:
        """The hand lets go of the tip (the robot stays where it was: gravity compensation)."""
        if self.rig is None:
            raise Refused("there is no simulated rig: this robot is on a real bus", 404)

        def fn(rt):
            self.rig.hand(None, site=frame)
            return {"ok": True, "target": None}
        return self.call(fn)

    # what the API reads ---------------------------------------------------------------------------------
    def file(self, name: str) -> str:
        """One of the current model version's files, made when first asked for (the 3D view
        needs the URDF at once; the SRDF's collision matrix takes a while)."""
        robot, version = self.rt.robot, self.rt.version
        if self._files.get("") != str(version):
            self._files = {"": str(version)}
        if name not in self._files:
            self._files[name] = robot.file(name)
        return self._files[name]

    def describe(self) -> dict:
        """The current robot for the API (computed once per model version)."""
        version = self.rt.version
        cached = self._described
        if cached is None or cached[0] != version:
            cached = self._described = (version, self._describe())
        return cached[1]

    def _describe(self) -> dict:
        robot = self.rt.robot
        names = name_modules(robot.modules).module
        net = robot.network_json()["slaves"]
        modules = [
            {"label": names[m.index], "module": m.description.name, "kind": m.description.kind,
             "type": m.description.identifier.type, "serial": m.serial, "positions": list(m.slaves),
             "parent": names[m.parent] if m.parent is not None else None, "connector": m.connector,
             "omega_deg": float(np.degrees(m.omega))}
            for m in robot.modules.modules
        ]
        return {
            "model_version": self.rt.version,
            "dof": robot.dof,
            "chains": [{"name": c.name, "tip": c.tip, "joints": list(c.joints), "tool": c.tool_kind} for c in robot.chains],
            "joints": [{"name": j.name, "serial": j.serial, "lower": j.lower, "upper": j.upper, "velocity": j.velocity,
                        "effort": j.effort} for j in robot.joints],
            "modules": modules,
            "network": [{"position": s["position"], "parent": s["parent"], "parent_port": s["parent_port"],
                         "open_ports": s["open_ports"], "product_code": s["product_code"], "serial": s["serial"],
                         "module": s["module"]} for s in net],
            "aim": incidence_matrix(robot.network).as_json(),
            "bodies": [{"name": b.name, "module": b.module, "mass": b.mass} for b in robot.bodies.bodies],
            "edges": [{"name": e.name, "kind": e.kind, "parent": e.parent, "child": e.child} for e in robot.bodies.edges],
            "home": robot.q_home.tolist(),
        }

    def rig_layout(self) -> dict:
        """The simulated rig as the person sees it: its modules (by their labels) and the free
        connectors where a module can be plugged now (for the build panel)."""
        if self.rig is None:
            return {"modules": [], "free_connectors": []}
        asm = self.rig.assembly
        used = {(m.parent, m.connector) for m in asm.modules if m.parent}
        free = []
        for m in asm.modules:
            for c in self.rig.catalog.by_name(m.module).outputs:
                if (m.name, c.name) not in used:
                    free.append({"parent": m.name, "connector": c.name, "module": m.module})
        modules = [{"label": m.name, "module": m.module, "parent": m.parent, "connector": m.connector,
                    "serial": asm.serial_of(i)} for i, m in enumerate(asm.modules)]
        return {"modules": modules, "free_connectors": free}


def _mm(p) -> str:
    return "(" + ", ".join(f"{1e3 * x:.1f}" for x in p) + ") mm"


def _answer(answers: list[tuple[Future, bool, Any]]) -> None:
    for future, ok, value in answers:
        if ok:
            future.set_result(value)
        else:
            future.set_exception(value)


def _design_message(data: dict) -> str:
    if data.get("done"):
        return f"design search done: {data['evaluated']} assemblies evaluated"
    return f"design search: {data['evaluated']} of at most {data['budget']} evaluated"
