"""The fixed-rate runtime: read state -> plugins -> write torques, and follow the bus.

Every cycle reads the backend, runs the plugins in order (the controller writes the
torque) and writes it back. A bus watcher polls the bus a few times a second; when the
slaves change it holds the robot (every drive holds its position with its own loop, as
the paper's joint modules do), rebuilds the model into a new versioned folder, re-shapes the plugins and
resumes, with no user input. A change that cannot be modelled keeps the robot held and is
reported; the previous model stays as it was.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, Sequence

import numpy as np

from ..bus.snapshot import BusSnapshot
from ..catalog import Catalog, LiveCatalog
from ..documents import next_version_number
from ..errors import BusFault, PlugworkError
from ..model import RobotModel
from ..topology.changes import describe_change
from .api import RobotAPI
from .plugins import Plugin
from .priority import worker_thread
from .reconfigure import Rebuild, publish, rebuild, version_folder

if TYPE_CHECKING:
    from ..store import ModuleStore

log = logging.getLogger("plugwork.runtime")

class Backend(Protocol):
    """What the runtime needs of a robot: its bus, and joint I/O keyed by unit serial."""

    serials: tuple[int, ...]  # unit serial of each joint, in the order of read() and write()

    def snapshot(self) -> BusSnapshot:
        """A reading of the bus (raises PlugworkError when it cannot be read)."""

    def read(self):
        """This cycle's joints: an object with q, v, tau arrays (and `fresh`: False when the inputs did not come)."""

    def write(self, tau: np.ndarray, hold: np.ndarray | None = None) -> None:
        """This cycle's torques; hold[k]: drive k holds on its own."""

    def advance(self) -> None:
        """Simulation: one physics step; hardware: wait for the next cycle."""


@dataclass
class Reconfiguration:
    """One change of the bus and what the runtime made of it: the phases' times, the new version's folder, or why it holds."""

    time: float  # runtime clock (s) when the change was seen
    ok: bool
    dof_before: int
    dof_after: int
    phases_ms: dict[str, float]
    folder: Path | None = None
    reason: str = ""
    change: str = ""  # what changed on the bus, by slave and port
    resumed: bool = False  # a fault of the bus as modelled is over: no new model


#: cycles of timing kept (10 minutes at 1 kHz): a long-running loop must not grow
STATS_KEPT = 600_000


@dataclass
class LoopStats:
    """The loop's timing, bounded in length (STATS_KEPT cycles)."""

    cycles: int = 0
    overruns: int = 0  # realtime cycles that took longer than the period
    stale: int = 0  # cycles whose joint states did not come (the drives were told to hold)
    cycle_s: deque = field(default_factory=lambda: deque(maxlen=STATS_KEPT))  # compute time per cycle
    period_s: deque = field(default_factory=lambda: deque(maxlen=STATS_KEPT))  # realtime: start-to-start intervals

    def jitter_us(self, period: float) -> np.ndarray:
        """How far each cycle started from its period, in µs."""
        return np.abs(np.asarray(self.period_s) - period) * 1e6


class Runtime:
    """The fixed-rate loop over a backend: reads, runs the plugins, writes, and follows the bus as modules come and go."""

    def __init__(
        self,
        backend: Backend,
        catalog: Catalog | LiveCatalog,
        plugins: Sequence[Plugin],
        *,
        rate_hz: float = 1000.0,
        watch_hz: float = 5.0,
        out: Path | str | None = None,
        mounts: dict[int, float] | None = None,
        name: str = "plugwork",
        realtime: bool = False,
        rebuild_in_worker: bool | None = None,
        spin_s: float = 2e-4,
        store: "ModuleStore | None" = None,
    ) -> None:
        """`rebuild_in_worker` (default: when `realtime`): the bus is polled and a change is
        modelled in a worker thread while the loop keeps holding the robot at its rate; the
        new model is swapped in between two cycles. An unpaced simulation (not `realtime`)
        rebuilds between two cycles instead: its plant waits for the model, so no cycle is
        missed, and a run is the same every time.
        `spin_s`: realtime pacing sleeps until this close to the next cycle, then spins
        (0: sleep only, which leaves the interpreter to other threads).
        `store`: a module store whose identified parameters the models use, by unit serial
        (a store that cannot be read is reported once; the catalog's values are used)."""
        self.backend = backend
        # a LiveCatalog is read again when its files change (and the robot remodelled)
        self._live = catalog if isinstance(catalog, LiveCatalog) else None
        self.catalog = catalog.catalog if self._live is not None else catalog
        self.plugins = list(plugins)
        self._observers = [p for p in self.plugins if type(p).observe is not Plugin.observe]
        self.period = 1.0 / rate_hz
        self.watch_every = max(1, int(round(rate_hz / watch_hz)))
        self.out = Path(out) if out is not None else None
        self.mounts = mounts or {}
        self.name = name
        self.realtime = realtime
        self.spin_s = spin_s
        self.stats = LoopStats()
        self.reconfigurations: list[Reconfiguration] = []
        self.time = 0.0
        self.holding = False
        self.hold_reason = ""
        self.version = next_version_number(self.out) - 1 if self.out is not None else 0  # never overwrite
        self._k = 0
        self._seen: BusSnapshot | None = None  # the last reading of the bus
        self._modelled: BusSnapshot | None = None  # the reading the current model is of
        self._bus_fault = ""  # why the bus could not be read at the last poll
        in_worker = realtime if rebuild_in_worker is None else rebuild_in_worker
        self._worker = ThreadPoolExecutor(1, thread_name_prefix="plugwork-rebuild",
                                          initializer=worker_thread if realtime else None) if in_worker else None
        # the files (and the collision matrix, seconds for a new configuration) on a thread of
        # their own: the next change on the bus is not queued behind them
        self._writer = ThreadPoolExecutor(1, thread_name_prefix="plugwork-write",
                                          initializer=worker_thread if realtime else None) if in_worker else None
        self._pending = None  # the worker's poll (and rebuild) in flight
        self._writing = None  # the writer thread's writing of the last version's files
        self._changed = ""  # why the model is being rebuilt, set by the worker as soon as it sees it
        self._cycle_ended = threading.Event()
        self._next_start: float | None = None  # realtime: when the next cycle is due
        self.store = store
        self._store_fault = ""
        self._remodel = ""  # why the model is to be rebuilt though the bus did not change
        self._remodels = [0, 0]  # remodels asked for, and how many of them a rebuild has served

    # life cycle ----------------------------------------------------------------------------
    def start(self) -> "Runtime":
        """Discover what is on the bus and start every plugin; raises if it cannot be modelled."""
        t0 = time.perf_counter()
        snapshot = self.backend.snapshot()
        self._adopt(snapshot, t0, time.perf_counter(), before=0, hook="start")
        return self

    def stop(self) -> None:
        """Stop the plugins, wait for the last version's files, and shut the worker threads down."""
        for p in self.plugins:
            p.stop(self)
        self.files_written(None)
        if self._writer is not None:
            self._writer.shutdown(wait=True)
        if self._worker is not None:
            self._worker.shutdown(wait=True, cancel_futures=True)

    def files_written(self, timeout: float | None = 60.0) -> None:
        """Wait until the files of the model version last installed are written: after a
        hot-plug the worker writes them once control has resumed. Callable from any thread."""
        writing = self._writing
        if writing is not None:
            writing.result(timeout)

    def run(self, duration: float) -> None:
        """Run for `duration` seconds of cycles."""
        for _ in range(int(round(duration / self.period))):
            self.cycle()

    # one cycle -----------------------------------------------------------------------------
    def cycle(self) -> None:
        """One cycle: swap in a rebuilt model if one is ready, read, control (or hold), write."""
        clock = time.perf_counter
        t0 = clock()
        if self.realtime and self.stats.cycles:
            self._wait_until(self._next_start)
            t0 = clock()
            self.stats.period_s.append(t0 - self._last_start)
        if self._pending is not None and self._pending.done():
            self._swap_in()
        elif self._changed:
            self._hold(self._changed)
        if self._k % self.watch_every == 0 and self._pending is None:
            if self._worker is not None:
                self._pending = self._worker.submit(self._poll, self._seen, self.robot.dof)
            else:
                self.watch()
        mismatch = self._read()
        if mismatch:
            self._hold(mismatch)
        n = len(self.backend.serials)
        fresh = bool(getattr(self._state, "fresh", True))
        if self.holding or not fresh:  # never a torque from stale data or from a model in doubt
            self.stats.stale += not fresh
            self.command[:] = 0.0
            self.backend.write(np.zeros(n), np.ones(n, dtype=bool))
        else:
            for p in self.plugins:
                p.run(self, self.time)
            out = np.zeros(n)
            # model order -> backend order (a permutation); each drive told what makes it give the command
            out[self._index] = self.command / self._gain
            self.backend.write(out)
        for p in self._observers:
            p.observe(self, self.time)
        self.backend.advance()
        self._k += 1
        self.time = self._k * self.period
        self.stats.cycles += 1
        spent = clock() - t0
        self.stats.cycle_s.append(spent)
        self._cycle_ended.set()
        if self.realtime:
            self.stats.overruns += spent > self.period
            # an absolute schedule: a late wake-up is made up by the next cycle, not carried on;
            # more than a period late and the schedule starts again from now
            # a bus with distributed clocks keeps the cycle at its phase of SYNC0 (the backend's phase lock)
            nxt = (t0 if self._next_start is None else self._next_start) + self.period + getattr(
                self.backend, "pace_offset_s", 0.0)
            self._last_start = t0
            self._next_start = nxt if nxt > clock() - self.period else t0 + self.period

    def watch(self) -> Reconfiguration | None:
        """Poll the bus now; on a change, rebuild everything above it. Returns what happened."""
        return self._settle(self._poll(self._seen, self.robot.dof))

    def _catalog_changed(self) -> bool:
        return self._live is not None and self._live.changed()

    def _catalog_now(self) -> Catalog:
        return self._live.current() if self._live is not None else self.catalog

    def _poll(self, seen: BusSnapshot | None, before: int):
        """Poll the bus and, if it changed, build the new model (or the reason it cannot be);
        in the worker when there is one. Returns None when nothing changed."""
        clock = time.perf_counter
        t0 = clock()
        try:
            snapshot = self.backend.snapshot()
        except PlugworkError as e:
            return e
        asked = self._remodels[0]
        if snapshot == seen and not self._catalog_changed() and asked == self._remodels[1]:
            return None
        t_seen = clock()
        self._changed = "the bus changed" if snapshot != seen else self._remodel or "the catalog changed"
        try:
            catalog = self._catalog_now()
            quiet = self._quiet_moment if self._worker is not None else None
            result = rebuild(snapshot, catalog, self.mounts, self.name, quiet, self._units()), catalog
        except PlugworkError as e:
            result = e
        new = result[0].robot.network if isinstance(result, tuple) else None
        return snapshot, t0, t_seen, before, result, self._describe(snapshot, new), asked  # words, off the loop too

    def _quiet_moment(self) -> None:
        """In the worker: wait until the loop has just ended a cycle, so that a native call
        that holds the interpreter runs while the loop sleeps, not when it is due."""
        self._cycle_ended.clear()
        self._cycle_ended.wait(timeout=5 * self.period)

    def set_mount(self, serial: int, omega: float) -> None:
        """Ω of one unit (rad), which no bus can see: the model is rebuilt at the next poll."""
        self.mounts = {**self.mounts, serial: omega}
        self.remodel(f"the mount rotation of serial {serial} changed")

    def remodel(self, reason: str) -> None:
        """Rebuild the model at the next poll though the bus did not change (new identified
        parameters in the store, a mount rotation)."""
        self._remodel = reason
        self._remodels[0] += 1

    def _units(self) -> dict:
        """Identified parameters from the store; on a store fault, none (the catalog's), said once."""
        if self.store is None:
            return {}
        from ..errors import StoreError

        try:
            units = self.store.parameters()
        except StoreError as e:
            if str(e) != self._store_fault:
                self._store_fault = str(e)
                log.warning("using the catalog's parameters: %s", e)
            return {}
        self._store_fault = ""
        return units

    # internals -----------------------------------------------------------------------------
    def _swap_in(self) -> None:
        """Between two cycles: install what the worker built (or report why it could not)."""
        done, self._pending = self._pending.result(), None
        self._settle(done)

    def _settle(self, done) -> Reconfiguration | None:
        """Act on what a poll found: nothing, a bus that cannot be read, or a change with its
        new model (or the reason there is none)."""
        if isinstance(done, PlugworkError):
            self._cannot_read(done)
            return None
        if done is None:
            if self._bus_fault and self._seen is not None:
                self._resume()
            return None
        snapshot, t0, t_seen, before, result, change, asked = done
        why = self._changed or "the bus changed"
        self._changed = ""
        self._remodels[1] = asked  # one asked for while this rebuild ran gets the next poll
        self._seen = snapshot
        self._hold(why)
        if isinstance(result, PlugworkError):
            return self._refuse(result, t0, t_seen, before, change)
        result, self.catalog = result
        return self._adopt(snapshot, t0, t_seen, before, "reshape", result, change)

    def _cannot_read(self, e: PlugworkError) -> None:
        """The bus could not be read (a slave stuck below OP, a master that cannot enumerate):
        hold, say why once, and try again at the next poll."""
        self.holding, self.hold_reason = True, str(e) if isinstance(e, BusFault) else f"the bus cannot be read: {e}"
        if str(e) != self._bus_fault:
            self._bus_fault = str(e)
            log.warning("holding: %s", self.hold_reason)
            self.reconfigurations.append(Reconfiguration(self.time, False, self.robot.dof, self.robot.dof, {}, None,
                                                         self.hold_reason))
        if not isinstance(e, BusFault):
            self._seen = None  # whatever the bus is once it reads again, it is modelled afresh

    def _resume(self) -> None:
        """A slave's fault is over and the bus is as modelled: the plugins start again from
        where the robot stands (a drawing under way is given up), with no new model."""
        reason, self._bus_fault = self.hold_reason, ""
        self.holding, self.hold_reason = False, ""
        for p in self.plugins:
            p.reshape(self)
        log.info("resumed: %s is over", reason)
        self.reconfigurations.append(Reconfiguration(self.time, True, self.robot.dof, self.robot.dof, {}, None,
                                                     change=f"resumed: {reason} is over", resumed=True))

    def _describe(self, snapshot: BusSnapshot, network=None) -> str:
        """What changed since the model's snapshot (`network`: the new snapshot's tree, if built)."""
        def name(slave) -> str:
            desc = self.catalog.find(slave.vendor_id, slave.product_code, slave.revision)
            return desc.name if desc is not None else f"unknown product 0x{slave.product_code:08X}"

        if snapshot == self._modelled:
            return self._remodel or "the catalog changed"
        old = self.robot.network if self._modelled is not None else None
        return describe_change(self._modelled, snapshot, name, (old, network))

    def _refuse(self, e: PlugworkError, t0: float, t_seen: float, before: int, change: str) -> Reconfiguration:
        rec = Reconfiguration(self.time, False, before, before, {"read": (t_seen - t0) * 1e3}, None, str(e), change)
        self.hold_reason = f"{change}: cannot model the new bus: {e}" if change else f"cannot model the new bus: {e}"
        log.warning("holding: %s", self.hold_reason)
        self.reconfigurations.append(rec)
        return rec

    def _adopt(self, snapshot, t0: float, t_read: float, before: int, hook: str, result=None,
               change: str | None = None) -> Reconfiguration:
        """Install the model of `snapshot` and start or re-shape the plugins, timing each phase.
        Its files are written before a start (a folder that cannot be written stops it) and
        after a re-shape, once control has resumed."""
        clock = time.perf_counter
        if result is None:
            self.catalog = self._catalog_now()
            result = rebuild(snapshot, self.catalog, self.mounts, self.name, units=self._units())
        folder, phases = None, {"read": (t_read - t0) * 1e3, **result.phases_ms}
        if self.out is not None and hook == "start":
            folder, phases["write"] = publish(result, self.out, self.version + 1)
        self.version += 1
        change = self._describe(snapshot, result.robot.network) if change is None else change
        self._seen = self._modelled = snapshot
        self._bus_fault = ""
        self._install(result.robot)
        mismatch = self._read()
        t_plugins = clock()
        for p in self.plugins:
            getattr(p, hook)(self)
        phases["reshape"] = (clock() - t_plugins) * 1e3
        phases["total"] = (clock() - t0) * 1e3
        self.holding, self.hold_reason = bool(mismatch), mismatch
        if mismatch:
            log.warning("holding: %s", mismatch)
        rec = Reconfiguration(self.time, True, before, self.robot.dof, phases, folder, change=change)
        self.reconfigurations.append(rec)
        if self.out is not None and hook != "start":
            self._write_later(result, rec)
        log.info("%s %d -> %d DOF (%s): %s", "reconfigured" if before else "started with", before, self.robot.dof,
                 change, _fmt(phases))
        return rec

    def _write_later(self, result: Rebuild, rec: Reconfiguration) -> None:
        """The files of the version just installed: on the writer thread when there is one
        (the loop runs on meanwhile, and the rebuild worker is free for the next change),
        else now. A folder that cannot be written leaves the robot running on its new
        model, said once, with no folder on its record."""
        version = self.version
        rec.folder = version_folder(self.out, version, result.robot)

        def write() -> None:
            try:
                if self._writer is not None:  # the collision matrix's sampling, in the loop's quiet moments
                    result.robot.disabled_collisions(pace=self._quiet_moment)
                rec.phases_ms["write"] = publish(result, self.out, version)[1]
            except PlugworkError as e:
                rec.folder = None
                log.warning("model version %d runs but was not written: %s", version, e)

        if self._writer is not None:
            self._writing = self._writer.submit(write)
        else:
            write()

    def _install(self, robot: RobotModel) -> None:
        self.robot = robot
        # measured q, v, torque and the command, one block (4 x dof): a recording copies it at once
        self.joint_io = np.zeros((4, robot.dof))
        self.api = RobotAPI(robot, self.joint_io[:3])
        self.command = self.joint_io[3]
        self._gain = np.array([j.torque_gain for j in robot.joints])
        self._index: np.ndarray | None = None
        self._index_serials: tuple[int, ...] = ()

    def _read(self) -> str:
        """Copy the backend's joints into the API in model order; says why not if they do
        not match the model one to one (then the caller holds)."""
        state = self._state = self.backend.read()
        serials = tuple(self.backend.serials)
        if len(state.q) != len(serials):  # read while a backend swapped its drives: next cycle
            self._index = None
            return "the joints on the bus changed"
        if self._index is None or self._index_serials != serials:
            self._index = None
            repeated = _repeated(serials)
            if repeated:
                return "joint drives on the bus report the same unit serial: " + "; ".join(
                    f"serial {s} on drives {', '.join(map(str, k))}" for s, k in repeated.items())
            mine = [j.serial for j in self.robot.joints]
            if sorted(mine) != sorted(serials):
                return "the joints on the bus changed"
            pos = {s: i for i, s in enumerate(serials)}
            self._index = np.array([pos[s] for s in mine], dtype=int)
            self._index_serials = serials
        self.api.q[:] = state.q[self._index]
        self.api.v[:] = state.v[self._index]
        self.api.tau[:] = state.tau[self._index]
        return ""

    def _hold(self, reason: str) -> None:
        if not self.holding:
            self.holding, self.hold_reason = True, reason
            log.info("holding the robot: %s", reason)

    def _wait_until(self, deadline: float) -> None:
        clock = time.perf_counter
        remaining = deadline - clock()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while self.spin_s and clock() < deadline:
            pass


def _repeated(serials: Sequence[int]) -> dict[int, list[int]]:
    """Serials that more than one drive reports, with the drives' indices."""
    where: dict[int, list[int]] = {}
    for k, s in enumerate(serials):
        where.setdefault(s, []).append(k)
    return {s: k for s, k in where.items() if len(k) > 1}


def _fmt(phases: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.1f} ms" for k, v in phases.items())
