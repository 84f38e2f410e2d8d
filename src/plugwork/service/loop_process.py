"""The robot's loop in a process of its own, and the service's door into it.

The paper's two layers: the loop process holds the runtime (backend, controller, plugins,
rebuild worker) and the desks that hand it commands; the service process holds the web
server, the stream, design searches and file serving, so that none of them shares an
interpreter with the loop. Between them:

- the **state board** (`board.py`): the newest published state in shared memory, written
  once per cycle, read without a lock;
- the **command pipe**: a bounded number of calls in flight, each a desk's method by name
  with its arguments, answered with its result or its refusal (a refused command leaves
  the robot as it was, as in one process);
- the **event channel**: the loop's events, in order, for the stream.

If the service dies, the loop process keeps holding or tracking and takes no new command
(SIGTERM stops it, robot held first). If the loop process dies, the service reports
`fault` with the exit and refuses commands; on a real bus the drives hold on their
watchdog.
"""

from __future__ import annotations

import itertools
import logging
import multiprocessing
import os
import queue
import signal
import threading
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from multiprocessing.connection import Connection, wait
from typing import Any

from ..catalog import load_catalog
from ..errors import PlugworkError
from ..model import RobotModel
from .board import StateBoard
from .designs import DesignDesk
from .drawings import plan_and_keep, plan_and_start
from .identification import IdentificationDesk
from .host import Published, design_message, events_after, pack_state, unpack_state
from .modes import Mode, Refused

log = logging.getLogger("plugwork.service")

#: calls in flight at most; one more is refused (503) rather than queued without bound
IN_FLIGHT = 64
#: threads in the loop process that run the desks' methods (each waits for a cycle)
DESK_THREADS = 8
#: a call the loop process has not answered in this long is given up (s)
CALL_TIMEOUT_S = 120.0
#: events the loop process keeps for a service that does not read them (the oldest go)
EVENTS_KEPT = 2000
#: the desks whose methods the service may call by name
DESKS = ("moves", "teaching", "drawings", "tools", "model", "rig", "excitation")


@dataclass(frozen=True)
class LoopRecipe:
    """What the loop process builds its robot from (as `plugwork serve` was given it)."""

    example: str | None
    bus: str | None
    catalog: tuple[str, ...]
    opts: Any  # ServeOptions
    mounts: dict[int, float] = field(default_factory=dict)


# the loop process ---------------------------------------------------------------------------------
def _loop_main(recipe: LoopRecipe, commands: Connection, events: Connection) -> None:
    """The loop process: build and start the robot, answer the service's calls, send its
    events, until asked to stop (the service's stop, or SIGTERM)."""
    from .server import host_for

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the service, which stops this process in order
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda s, f: stop.set())
    logging.basicConfig(level=logging.WARNING, format="plugwork loop: %(message)s")
    try:
        host = host_for(recipe.example, recipe.bus, load_catalog(recipe.catalog), recipe.opts, recipe.mounts)
        board = StateBoard(f"plugwork-loop-{os.getpid()}", create=True)
    except Exception as e:
        events.send(("failed", _said(e)))
        return
    outbox: queue.Queue = queue.Queue(maxsize=EVENTS_KEPT)

    def tell(e: dict) -> None:  # the loop thread: never waits for the service
        try:
            outbox.put_nowait(e)
        except queue.Full:
            pass

    host.publish_to, host.tell = (lambda state: board.write(pack_state(state))), tell
    try:
        host.start()
    except Exception as e:
        board.close()
        events.send(("failed", _said(e)))
        return
    events.send(("ready", {"board": board.name, "pid": os.getpid(), "dof": host.dof, "live_port": host.live_port}))
    sender = threading.Thread(target=_send_events, args=(outbox, events), name="plugwork-events", daemon=True)
    sender.start()
    reader = threading.Thread(target=_serve_calls, args=(host, commands, stop), name="plugwork-calls", daemon=True)
    reader.start()
    stop.wait()
    host.stop()  # the robot held first
    board.close()
    try:
        outbox.put(None, timeout=1.0)  # a full outbox: the service stopped reading (or is gone)
    except queue.Full:
        return
    sender.join(timeout=2.0)


def _send_events(outbox: queue.Queue, events: Connection) -> None:
    while (e := outbox.get()) is not None:
        try:
            events.send(("event", e))
        except OSError:  # the service is gone
            return


def _serve_calls(host, commands: Connection, stop: threading.Event) -> None:
    """Read the service's calls and run each in a desk thread; answer each on the same pipe.
    When the service goes, the robot goes on as it was and no new call comes."""
    lock = threading.Lock()

    def run(cid: int | None, path: str, args: tuple, kwargs: dict) -> None:
        try:
            answer = (cid, True, _resolve(host, path)(*args, **kwargs))
        except BaseException as e:  # every failure goes back to the caller, as in one process
            answer = (cid, False, _portable(e))
        if cid is None:
            return
        try:
            with lock:
                commands.send(answer)
        except OSError:
            pass
        except Exception as e:  # an answer that does not pickle: a defect, said to the caller
            with lock:
                commands.send((cid, False, ("error", f"the answer to {path} could not be sent: {e}", 500)))

    with ThreadPoolExecutor(DESK_THREADS, thread_name_prefix="plugwork-desk") as pool:
        while not stop.is_set():
            try:
                message = commands.recv()
            except (EOFError, OSError):
                log.warning("the service is gone: the robot goes on as it was and takes no new command "
                            "(SIGTERM to process %d stops it, held first)", os.getpid())
                return
            if message == "stop":
                stop.set()
                return
            pool.submit(run, *message)


def _resolve(host, path: str):
    desk, _, method = path.rpartition(".")
    if desk and desk not in DESKS or method.startswith("_"):
        raise Refused(f"no call {path!r}", 404)
    return getattr(getattr(host, desk) if desk else host, method)


def _portable(e: BaseException) -> tuple[str, str, int]:
    """An exception as the service re-raises it (its kind, its message, its HTTP status)."""
    if isinstance(e, Refused):
        return ("refused", str(e), e.status)
    if isinstance(e, PlugworkError):
        return ("mistake", str(e), 422)
    return ("error", _said(e), 500)


def _raise(kind: str, message: str, status: int):
    if kind == "refused":
        raise Refused(message, status)
    if kind == "mistake":
        raise PlugworkError(message)
    raise RuntimeError(message)


def _said(e: BaseException) -> str:
    return str(e) if isinstance(e, PlugworkError) else f"{type(e).__name__}: {e}"


# the service's side -------------------------------------------------------------------------------
class _Desk:
    """A desk of the loop process, called by method name."""

    def __init__(self, host: "LoopHost", name: str) -> None:
        self._host, self._name = host, name

    def __getattr__(self, method: str):
        return lambda *args, **kwargs: self._host.call(f"{self._name}.{method}", *args, **kwargs)


class _ModelReads(_Desk):
    """The model desk, whose reads (the robot's description, its files) are kept here per
    model version: the app reads them often, and each would take the loop process's
    interpreter to pickle tens of kilobytes."""

    def __init__(self, host: "LoopHost", name: str) -> None:
        super().__init__(host, name)
        self._kept: dict[tuple, Any] = {}  # (model version, method, *args) -> answer

    def _read(self, method: str, *args) -> Any:
        version = self._host.version()
        key = (version, method, *args)
        if key not in self._kept:
            value = self._host.call(f"model.{method}", *args)
            if self._host.version() != version:  # remodelled meanwhile: the answer may be of either
                return value
            self._kept = {k: v for k, v in self._kept.items() if k[0] == version}
            self._kept[key] = value
        return self._kept[key]

    def describe(self) -> dict:
        """The current robot for the API."""
        return self._read("describe")

    def file(self, name: str) -> str:
        """One of the current model version's files."""
        return self._read("file", name)


class _DrawingPlans(_Desk):
    """The drawing desk, whose plans are made here (half a second of the interpreter each,
    which the loop's process must not spend) and handed to the loop's desk to keep and run."""

    def plan(self, shape: str | None, svg: str | None, size_mm: float | None, frame: str | None = None) -> dict:
        """Plan a drawing on a tip's taught sheet from where that tip is now (see DrawingDesk.plan)."""
        return plan_and_keep(self, self._host.robot, shape, svg, size_mm, frame)

    def run(self, job_id: str) -> dict:
        """Draw a planned drawing, planned again here from where the tip is now."""
        return plan_and_start(self, self._host.robot, job_id)


class LoopHost:
    """The robot host as the service sees it when the loop runs in its own process: the same
    desks and reads as `RobotHost`, each call sent to the loop process and its answer awaited."""

    def __init__(self, recipe: LoopRecipe) -> None:
        self.recipe = recipe
        self.catalog = load_catalog(recipe.catalog)
        self.designs = DesignDesk(self.catalog, lambda **data: self.tell("announce", "design", design_message(data), **data))
        for name in DESKS:
            setattr(self, name, {"model": _ModelReads, "drawings": _DrawingPlans}.get(name, _Desk)(self, name))
        # estimates are made here, from what the loop's excitation desk recorded
        self.identification = IdentificationDesk(self.excitation, self.robot, self._store,
                                                 lambda message, **data: self.tell("announce", "identification", message, **data))
        self._module_store = None
        self.events: deque = deque(maxlen=EVENTS_KEPT)
        self.gone: str | None = None  # why the loop process is no more
        self._info: dict = {}
        self._board: StateBoard | None = None
        self._proc = None
        self._pending: dict[int, Future] = {}
        self._ids = itertools.count(1)
        self._slots = threading.BoundedSemaphore(IN_FLIGHT)
        self._send = threading.Lock()
        self._seen: tuple[bytes, Published] | None = None
        self._stopping = False
        self._robot: tuple[int, RobotModel] | None = None

    # life cycle ---------------------------------------------------------------------------------
    def start(self, timeout: float = 600.0) -> "LoopHost":
        """Start the loop process and wait until its robot runs (discovery included)."""
        ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: no threads or locks inherited
        self._calls, child_calls = ctx.Pipe()
        self._events, child_events = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_loop_main, args=(self.recipe, child_calls, child_events),
                                 name="plugwork-loop", daemon=False)
        self._proc.start()
        child_calls.close()
        child_events.close()
        end = time.monotonic() + timeout
        while not self._events.poll(0.1):
            if not self._proc.is_alive() or time.monotonic() > end:
                self._proc.kill()
                raise PlugworkError(f"the loop process did not start (exit code {self._proc.exitcode})")
        kind, info = self._events.recv()
        if kind == "failed":
            self._proc.join(timeout=5.0)
            raise PlugworkError(info)
        self._info = info
        self._board = StateBoard(info["board"], create=False)
        threading.Thread(target=self._listen, name="plugwork-loop-listener", daemon=True).start()
        return self

    def stop(self, timeout: float = 10.0) -> None:
        """Hold the robot and stop the loop process (it holds before it stops)."""
        if self._proc is None:
            return
        self._stopping = True
        try:
            with self._send:
                self._calls.send("stop")
        except OSError:
            pass
        self._proc.join(timeout)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout)
        self._proc = None

    @property
    def pid(self) -> int | None:
        """The loop process's id, once it runs."""
        return self._info.get("pid")

    @property
    def dof(self) -> int:
        """The robot's degrees of freedom when it started."""
        return self._info["dof"]

    @property
    def live_port(self) -> int | None:
        """The port of the live view in Foxglove, when there is one."""
        return self._info.get("live_port")

    # reads ----------------------------------------------------------------------------------------
    @property
    def state(self) -> Published | None:
        """The newest state the loop published; once the loop process is gone, its last one,
        in fault with the reason."""
        data = self._board.read() if self._board is not None else None
        if data is None:
            return None
        if self._seen is None or self._seen[0] is not data:  # one decoding per state, however many read it
            s = unpack_state(data)
            self._seen = (data, s if self.gone is None else replace(s, mode=Mode.FAULT, reason=self.gone))
        return self._seen[1]

    @property
    def mode(self) -> Mode:
        """The mode the newest state shows."""
        s = self.state
        return s.mode if s is not None else Mode.HELD

    def events_since(self, seq: int) -> list[dict]:
        """Events after sequence number `seq` (for the stream)."""
        return events_after(self.events, seq)

    def robot(self, version: int) -> RobotModel:
        """The robot of model version `version`, a copy kept here (built again from the loop's)."""
        if self._robot is None or self._robot[0] != version:
            self._robot = self.call("robot_model")
        if self._robot[0] != version:
            raise Refused("the robot changed while the request was on its way; ask again")
        return self._robot[1]

    def _store(self):
        """The module store the loop's runtime uses, opened here too (SQLite and PostgreSQL take
        a writer beside readers)."""
        if self._module_store is None and self.recipe.opts.store is not None:
            from ..store import ModuleStore

            self._module_store = ModuleStore(self.recipe.opts.store)
        return self._module_store

    def version(self) -> int:
        """The model version the newest state shows (-1 before the first)."""
        s = self.state
        return s.model_version if s is not None else -1

    # calls ----------------------------------------------------------------------------------------
    def call(self, path: str, *args, **kwargs) -> Any:
        """Call a method of the loop process's host (`set_mode`) or of one of its desks
        (`moves.move_joints`) and wait for its answer."""
        if self.gone is not None:
            raise Refused(f"the robot's loop is not running: {self.gone}", 503)
        if not self._slots.acquire(blocking=False):
            raise Refused(f"{IN_FLIGHT} calls to the robot are waiting already; try again", 503)
        cid = next(self._ids)
        future = self._pending[cid] = Future()
        try:
            with self._send:
                self._calls.send((cid, path, args, kwargs))
            ok, value = future.result(CALL_TIMEOUT_S)
        except TimeoutError:
            raise Refused(f"the robot's loop process did not answer {path} in {CALL_TIMEOUT_S:g} s", 504) from None
        except OSError:
            raise Refused(f"the robot's loop is not running: {self.gone or 'its pipe is closed'}", 503) from None
        finally:
            self._pending.pop(cid, None)
            self._slots.release()
        if not ok:
            _raise(*value)
        return value

    def tell(self, path: str, *args, **kwargs) -> None:
        """Call without waiting for an answer (a design search's progress)."""
        if self.gone is None:
            try:
                with self._send:
                    self._calls.send((None, path, args, kwargs))
            except OSError:
                pass

    def set_mode(self, mode: Mode) -> dict:
        """Change mode, if the loop's state machine allows it."""
        return self.call("set_mode", mode)

    def build_design(self, job_id: str, rank: int) -> dict:
        """The simulated rig becomes proposal `rank` of design search `job_id` (searched here)."""
        return self.call("rig.build", self.designs.proposal(job_id, rank), job_id, rank)

    # the listener ---------------------------------------------------------------------------------
    def _listen(self) -> None:
        """Answers and events, until the loop process ends."""
        sources = [self._calls, self._events, self._proc.sentinel]
        while True:
            for ready in wait(sources):
                if ready is self._proc.sentinel:
                    return self._lost()
                try:
                    message = ready.recv()
                except (EOFError, OSError):
                    return self._lost()
                if ready is self._events:
                    self.events.append(message[1])
                else:
                    cid, ok, value = message
                    future = self._pending.get(cid)
                    if future is not None and not future.done():
                        future.set_result((ok, value))

    def _lost(self) -> None:
        proc = self._proc
        if proc is not None:
            proc.join(timeout=1.0)
        code = proc.exitcode if proc is not None else None
        said = {None: "it did not exit", 0: "it stopped"}.get(code, f"exit code {code}")
        if code is not None and code < 0:
            said = f"killed by {signal.Signals(-code).name}"
        self.gone = ("the robot was stopped" if self._stopping else
                     f"the loop process ended ({said}); on a real bus the drives hold on their watchdog")
        for future in list(self._pending.values()):
            if not future.done():
                future.set_exception(OSError(self.gone))
        if self._stopping:
            return
        seq = max((e["seq"] for e in list(self.events)), default=0) + 1
        self._seen = None  # the last state, read again in fault
        s = self.state
        self.events.append({"type": "event", "event": "fault", "seq": seq, "time": s.time if s else 0.0,
                            "message": f"fault: {self.gone}", "reason": self.gone})
        log.error("fault: %s", self.gone)
