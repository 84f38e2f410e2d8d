"""The robot host: the runtime's loop in its own thread, the one door into it, and its desks.

The loop thread owns the robot: it alone touches the runtime, the controller and the
backend. Everything else hands it a command (a function of the runtime) that it runs at
the start of a cycle, so mode changes and references take effect at a cycle boundary and
a refused request leaves the robot as it was; the command's answer is given once that
cycle's state is published. After every cycle it publishes one immutable snapshot of the
state; readers take the newest one at their own pace and the loop never waits for them. A
bus change is modelled in a worker while the loop holds the robot.

`plugwork serve` runs a host in a process of its own (`loop_process.py`), its published states
on a state board and its events on a channel. The core here owns the loop, the door, the
events and the mode (its one writer). Each resource has a desk (moves, teaching, drawings,
tools, the rig, the model, designs) that works through the narrow `Door` and, where it must, looks
at every cycle (`observe`) or at a change of mode (`on_mode`).
"""

from __future__ import annotations

import logging
import pickle
import queue
import threading
import time
from collections import deque
from concurrent.futures import Future
from dataclasses import asdict, dataclass
from itertools import islice
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np
import pinocchio as pin

from ..catalog import Catalog, LiveCatalog
from ..control import PAPER_STACK, StackSpec
from ..control.controller import warm_up
from ..drawing import DrawPlugin, TeachPlugin
from ..identify import ExcitePlugin
from ..model import RobotModel
from ..record import dumps_event, recording
from ..runtime import ControllerPlugin, Runtime
from ..runtime.priority import realtime_thread
from .designs import DesignDesk
from .drawings import DrawingDesk
from .identification import ExcitationDesk, IdentificationDesk
from .modes import Mode, Refused, check_transition
from .model import ModelDesk
from .motion import MotionPlugin
from .moves import MotionDesk
from .rig import RigDesk
from .teaching import TeachingDesk
from .tools import ToolDesk

log = logging.getLogger("plugwork.service")


@dataclass(frozen=True)
class Published:
    """One cycle's state, as the loop saw it (never mutated after publication)."""

    time: float
    mode: Mode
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
    drawing: tuple[str, float] | None  # the running drawing: its id and how far it is (0..1)
    dc_sync_error_ns: int | None = None  # a bus with distributed clocks: the largest system-time difference
    drive_inputs: dict[int, dict[str, int]] | None = None  # CiA 402 drives: the inputs their descriptions add
    tools: dict[str, dict] | None = None  # chain tip -> its tool's reading (width, command, holding, moving)
    objects: dict[str, dict] | None = None  # a simulated rig's objects on the table: name -> position, quaternion, size


_ARRAYS = ("q", "v", "tau")


def pack_state(s: Published) -> bytes:
    """A published state as bytes for the state board (arrays as their raw float64 bytes)."""
    d = dict(s.__dict__)
    d["mode"] = s.mode.value
    for name in _ARRAYS:
        d[name] = s.__dict__[name].tobytes()
    d["tips"] = {k: (p.tobytes(), R.tobytes()) for k, (p, R) in s.tips.items()}
    return pickle.dumps(d, protocol=pickle.HIGHEST_PROTOCOL)


def unpack_state(data: bytes) -> Published:
    """The published state `pack_state` made (its arrays read-only)."""
    d = pickle.loads(data)
    d["mode"] = Mode(d["mode"])
    for name in _ARRAYS:
        d[name] = np.frombuffer(d[name])
    d["tips"] = {k: (np.frombuffer(p), np.frombuffer(R).reshape(3, 3)) for k, (p, R) in d["tips"].items()}
    return Published(**d)


class Door(Protocol):
    """What a desk may ask of the host core. Off the loop a desk reads of `rt` only what a
    model version fixes (its robot, version, period, store); everything else goes through
    `call`, whose function runs in the loop thread with the runtime."""

    rt: Runtime
    state: Published | None
    mode: Mode

    def call(self, fn: Callable[[Runtime], Any], timeout: float = 5.0) -> Any:
        """Run `fn(runtime)` in the loop thread at the next cycle; its answer."""

    def event(self, kind: str, message: str, **data) -> None:
        """An event for the stream (loop thread)."""

    def enter(self, mode: Mode, reason: str = "") -> None:
        """Change the mode (loop thread); every desk's `on_mode` sees it."""

    def require(self, *modes: Mode) -> None:
        """Refuse unless the robot is in one of `modes`."""


class RobotHost:
    """The robot behind the service: the runtime in its loop thread, one door for commands,
    the state it publishes, and a desk per resource."""

    def __init__(self, backend, catalog: Catalog, *, rig=None, out: Path | None = None,
                 mounts: dict[int, float] | None = None, rate_hz: float = 1000.0, watch_hz: float = 5.0,
                 stack: StackSpec = PAPER_STACK, name: str = "plugwork", store: Path | str | None = None,
                 record: Path | None = None, foxglove: tuple[str, int] | None = None) -> None:
        """`rig`: the simulated rig, when there is one; `store`: the module store whose
        identified parameters the models use and where the units' history is kept; `record`:
        the run as an MCAP file, the service's events with it; `foxglove`: the same live, on
        a Foxglove WebSocket server at (host, port)."""
        self.control = ControllerPlugin(stack)
        self.moves = MotionDesk(self, MotionPlugin(self.control))
        self.teaching = TeachingDesk(self, TeachPlugin(self.control))
        self.drawings = DrawingDesk(self, DrawPlugin(self.control), self.teaching.sheet)
        self.excitation = ExcitationDesk(self, ExcitePlugin(self.control))
        # the excitation's torque replaces the controller's: it runs after it
        plugins = [self.teaching.plugin, self.drawings.plugin, self.moves.plugin, self.control, self.excitation.plugin]
        module_store = None
        if store is not None:
            from ..runtime import HistoryPlugin
            from ..store import ModuleStore

            module_store = ModuleStore(store)
            plugins.append(HistoryPlugin(module_store))
        self.recording = recording(record, draw=self.drawings.plugin, live=foxglove)
        if self.recording is not None:
            plugins.append(self.recording)
        self.rt = Runtime(backend, LiveCatalog.following(catalog), plugins, rate_hz=rate_hz,
                          watch_hz=watch_hz, out=out, mounts=mounts, name=name, realtime=True,
                          rebuild_in_worker=True, spin_s=1e-4, store=module_store)
        self.catalog = catalog
        self.designs = DesignDesk(catalog, lambda **data: self.announce("design", design_message(data), **data))
        self.rig = RigDesk(self, rig)
        self.model = ModelDesk(self)
        self.tools = ToolDesk(self)
        self.identification = IdentificationDesk(self.excitation, lambda version: self.rt.robot, lambda: self.rt.store,
                                                 lambda message, **data: self.announce("identification", message, **data))
        self._desks = (self.teaching, self.drawings, self.moves, self.excitation)  # those that watch the cycles and the mode
        self.mode, self.reason = Mode.HELD, ""
        self.events: deque = deque(maxlen=2000)
        self._seq = 0
        self._commands: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.state: Published | None = None
        self._version = 0
        self._p99 = 0.0
        #: where else each published state and each event go (the loop process's board and channel)
        self.publish_to: Callable[[Published], None] | None = None
        self.tell: Callable[[dict], None] | None = None

    # life cycle ---------------------------------------------------------------------------------
    def start(self) -> "RobotHost":
        """Discover, start the plugins held, and run the loop thread."""
        warm_up()
        self.rt.start()
        self.enter(Mode.HELD)
        self._version = self.rt.version
        self._bind_tips()
        self._publish()
        self.event("started", f"started: the {self.rt.robot.dof}-DOF robot, model version {self.rt.version}, held",
                   dof=self.rt.robot.dof, model_version=self.rt.version)
        self._thread = threading.Thread(target=self._loop, name="plugwork-loop", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Hold the robot, then stop the loop (and the rebuild worker)."""
        if self._thread is None:
            return
        try:
            self.call(lambda rt: self.enter(Mode.HELD, "stopping"), timeout=2.0)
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

    @property
    def dof(self) -> int:
        """The robot's degrees of freedom (its current model)."""
        return self.rt.robot.dof

    @property
    def live_port(self) -> int | None:
        """The port of the live view in Foxglove, when there is one."""
        return self.recording.recorder.live_port if self.recording is not None else None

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
                self.enter(Mode.FAULT, f"internal error in the loop: {type(e).__name__}: {e}")
                self.event("fault", f"fault: {self.reason}", reason=self.reason)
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
            self.enter(Mode.HELD, rt.hold_reason)
            self.event("held", f"mode: {before} → held, by the runtime: {rt.hold_reason}", reason=rt.hold_reason,
                       **{"from": before, "to": Mode.HELD})
        for rec in rt.reconfigurations[n_before:]:
            if rec.resumed:  # the same model: held where the robot stands until someone runs it again
                self.enter(Mode.HELD)
                self.event("resumed", rec.change)
            elif rec.ok:
                self._version = rt.version
                self._bind_tips()
                self.enter(Mode.HELD)
                self.event("reconfigured", f"reconfigured: {rec.dof_before} → {rec.dof_after} DOF, model version "
                           f"{rt.version}, in {rec.phases_ms['total']:.1f} ms; held (taught points and the sheet are kept)",
                           dof=rec.dof_after, dof_before=rec.dof_before, model_version=rt.version,
                           phases_ms=rec.phases_ms, folder=str(rec.folder) if rec.folder else None)
            else:
                self.enter(Mode.FAULT, rec.reason)
                self.event("fault", f"fault: {rec.reason}", reason=rec.reason)
        for desk in self._desks:
            desk.observe(rt)
        if rt.stats.cycles % 250 == 0 and rt.stats.period_s:
            recent = np.fromiter(islice(reversed(rt.stats.period_s), 2000), float)
            self._p99 = float(np.percentile(recent, 99) * 1e6)

    def _bind_tips(self) -> None:
        robot = self.rt.robot
        self._model = robot.dynamics.model
        self._data = robot.dynamics.data  # _publish runs in the loop thread
        self._tip_ids = {c.tip: robot.dynamics.frame_id(c.tip) for c in robot.chains}
        self._tool_tips = {c.tool_serial: c.tip for c in robot.chains if c.actuation is not None}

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
            k, z, rt.stats.cycles, rt.stats.overruns, self._p99, self.drawings.now(rt.time),
            getattr(rt.backend, "dc_sync_error_ns", None),
            rt.backend.drive_inputs() if hasattr(rt.backend, "drive_inputs") else None,
            self._tools(rt.backend),
            rt.backend.objects() if hasattr(rt.backend, "objects") else None,
        )
        if self.publish_to is not None:
            self.publish_to(self.state)

    def _tools(self, backend) -> dict[str, dict] | None:
        """The tools' readings by chain tip (a backend that reads none: None)."""
        if not self._tool_tips or not hasattr(backend, "tools"):
            return None
        return {self._tool_tips[serial]: asdict(r) for serial, r in backend.tools().items() if serial in self._tool_tips}

    # events ---------------------------------------------------------------------------------------
    def event(self, kind: str, message: str, **data) -> None:
        """An event for the stream: its kind, one sentence for a person (from what to what,
        and why), and its data for a script."""
        self._seq += 1
        e = {"type": "event", "event": kind, "seq": self._seq, "time": self.rt.time, "message": message, **data}
        self.events.append(e)
        if self.tell is not None:
            self.tell(e)
        if self.recording is not None:
            self.recording.recorder.event(self.rt.time, dumps_event(kind, message, **data), "/plugwork/service/events")

    def announce(self, kind: str, message: str, **data) -> None:
        """An event from off the loop (a design search's progress): the loop thread writes it."""
        self.submit(lambda rt: self.event(kind, message, **data))

    def events_since(self, seq: int) -> list[dict]:
        """Events after sequence number `seq` (for the stream)."""
        return events_after(self.events, seq)

    # the mode (loop thread) -----------------------------------------------------------------------
    def enter(self, mode: Mode, reason: str = "") -> None:
        """The one writer of the mode: the desks leave what the old mode did, the controller
        takes what the new one asks (held: damped gravity compensation; running: the stack,
        holding where the robot is)."""
        rt, before = self.rt, self.mode
        for desk in self._desks:
            desk.on_mode(rt, before, mode)
        if mode in (Mode.HELD, Mode.FAULT):
            self.control.free(ControllerPlugin.HOLD_DAMPING)
        elif mode == Mode.RUNNING and (self.control.gravity_only or before != Mode.RUNNING):
            self.control.resume(rt)
        self.mode, self.reason = mode, reason

    def set_mode(self, mode: Mode) -> dict:
        """Change mode, if the state machine allows it."""
        mode = Mode(mode)

        def fn(rt):
            check_transition(self.mode, mode)
            if rt.holding:
                raise Refused(f"the robot is held by the runtime: {rt.hold_reason}")
            if mode != self.mode:
                before = self.mode
                self.enter(mode)
                self.event("mode", f"mode: {before} → {mode}", mode=mode, **{"from": before, "to": mode})
            return {"mode": self.mode}
        return self.call(fn)

    def require(self, *modes: Mode) -> None:
        """Refuse (409) unless the robot is in one of `modes`."""
        if self.mode not in modes:
            raise Refused(f"the robot is {self.mode}: this needs it {' or '.join(modes)}")

    def robot_model(self) -> tuple[int, RobotModel]:
        """The model version and its robot, as one cycle saw them (a service that plans in a
        process of its own gets a copy of the robot, built again there)."""
        return self.call(lambda rt: (self._version, rt.robot))

    def build_design(self, job_id: str, rank: int) -> dict:
        """The simulated rig becomes proposal `rank` of design search `job_id`."""
        return self.rig.build(self.designs.proposal(job_id, rank), job_id, rank)


def events_after(events: deque, seq: int) -> list[dict]:
    """The events of `events` after sequence number `seq` (a copy: the loop appends meanwhile)."""
    return [e for e in list(events) if e["seq"] > seq]


def _answer(answers: list[tuple[Future, bool, Any]]) -> None:
    for future, ok, value in answers:
        if ok:
            future.set_result(value)
        else:
            future.set_exception(value)


def design_message(data: dict) -> str:
    """A design search's progress, said for a person."""
    if data.get("done"):
        return f"design search done: {data['evaluated']} assemblies evaluated"
    return f"design search: {data['evaluated']} of at most {data['budget']} evaluated"
