"""The module history as a runtime plugin: which units form each robot, their time in
operation, their peak torque against their limit and the faults they saw, written to the
module store on a thread of its own so that the control loop never waits for a disk or a
server. What cannot be written (a store that is away) is kept, in order and with its own
times, and written when the store is back; each is said once."""

from __future__ import annotations

import logging
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import numpy as np

from ..errors import StoreError
from .plugins import Plugin

if TYPE_CHECKING:
    from ..store import ModuleStore
    from .loop import Runtime

log = logging.getLogger("plugwork.history")


class HistoryPlugin(Plugin):
    """Keeps each unit's history in the module store: robots it was in, operating time, peak torque, faults."""

    FLUSH_S = 10.0  # seconds of operation between two writes
    KEPT = 100_000  # records kept while the store is away (the oldest go first beyond)

    def __init__(self, store: "ModuleStore") -> None:
        self.store = store
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="plugwork-history")
        self._waiting: deque = deque()  # (write, args, time) not yet in the store, oldest first
        self._away = ""  # why the store could not be written, while it cannot
        self._dropped = 0
        self._faults_seen = 0
        self._stale = 0
        self._serials: tuple[int, ...] = ()  # the units of the robot last bound (none before the start)

    def start(self, rt: "Runtime") -> None:
        """Record the first robot's units."""
        self._bind(rt)

    def reshape(self, rt: "Runtime") -> None:
        """Record the new robot's units."""
        self._flush(rt)
        self._bind(rt)

    def stop(self, rt: "Runtime") -> None:
        """Write what is queued and stop the writer thread."""
        self._flush(rt)
        self._pool.shutdown(wait=True)

    def run(self, rt: "Runtime", t: float) -> None:
        """Count operating time and peak torque per unit."""
        np.maximum(self._peak, np.abs(rt.command) / self._effort, out=self._peak)
        self._cycles += 1
        if self._cycles * rt.period >= self.FLUSH_S:
            self._flush(rt)

    def _bind(self, rt: "Runtime") -> None:
        from ..store import Seen

        robot = rt.robot
        self._joint_serials = [j.serial for j in robot.joints]
        self._effort = np.array([j.effort for j in robot.joints])
        self._peak = np.zeros(robot.dof)
        self._cycles = 0
        self._serials = [m.serial for m in robot.modules.modules]
        rec = rt.reconfigurations[-1] if rt.reconfigurations else None
        label = rec.folder.name if rec is not None and rec.folder is not None else f"{rt.name} v{rt.version:03d}"
        units = [Seen(m.serial, m.description.identifier.product_code, m.description.name) for m in robot.modules.modules]
        self._submit(self.store.saw, label, units)
        self._faults(rt)

    def _faults(self, rt: "Runtime") -> None:
        for rec in rt.reconfigurations[self._faults_seen:]:
            if not rec.ok:
                self._submit(self.store.fault, self._serials, rec.reason)
        self._faults_seen = len(rt.reconfigurations)
        stale = rt.stats.stale - self._stale
        if stale:
            self._submit(self.store.fault, self._serials, f"{stale} cycle(s) without fresh joint data (drives held)")
            self._stale = rt.stats.stale

    def _flush(self, rt: "Runtime") -> None:
        if not self._serials:  # never bound: the robot did not start
            return
        peaks = {s: 0.0 for s in self._serials}
        for s, p in zip(self._joint_serials, self._peak):
            peaks[s] = max(peaks[s], float(p))
        self._submit(self.store.operated, self._cycles * rt.period, peaks)
        self._peak[:] = 0
        self._cycles = 0
        self._faults(rt)

    @property
    def waiting(self) -> int:
        """Records not yet written (the store is away)."""
        return len(self._waiting)

    def _submit(self, fn, *args) -> None:
        self._pool.submit(self._write, fn, args, time.time())  # each record keeps the time it happened

    def _write(self, fn, args, when: float) -> None:
        """On the writer thread: this record after every one still waiting, in order."""
        self._waiting.append((fn, args, when))
        if len(self._waiting) > self.KEPT:
            self._waiting.popleft()
            self._dropped += 1
        while self._waiting:
            fn, args, when = self._waiting[0]
            try:
                fn(*args, when=when)
            except StoreError as e:  # the robot runs on; said once, and kept
                if not self._away:
                    self._away = str(e)
                    log.warning("module history kept here until the store is back: %s", e)
                return
            self._waiting.popleft()
        if self._away:
            lost = f" ({self._dropped} of the oldest records dropped)" if self._dropped else ""
            log.warning("the module store is back: the history kept meanwhile is written%s", lost)
            self._away, self._dropped = "", 0
