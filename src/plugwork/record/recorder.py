"""A run as an MCAP file that ROS 2 tools open as a bag (Foxglove, PlotJuggler, `ros2 bag`).

The loop stores each cycle as one row of numbers in shared memory (record.ring); a process
of its own (record.writer) encodes and writes them, so that recording never holds the
interpreter the loop runs in. A loop paced to the wall clock never waits for the writer:
rows it overwrites before they are taken are counted as lost and said once. A run that is
not paced (a simulation) waits for it instead, so that its recording is whole. A disk that
fails stops the recording with one message, never the robot.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import subprocess
import sys
import threading
import time
from multiprocessing import shared_memory
from multiprocessing.connection import Connection
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import PlugworkError
from ..model.robot import RobotModel
from .ring import CycleRing

log = logging.getLogger("plugwork.record")

#: rows the ring holds: the writer (which takes them every 20 ms) may fall this many cycles
#: behind (4 s at 1 kHz)
RING_ROWS = 1 << 12
#: joints a row has room for (4 MB of ring): a robot with more gets a ring of its own when
#: its model is installed, which costs that reconfiguration a few milliseconds
RING_DOF = 32
CHECK_EVERY = 64  # cycles between two looks at the writer (paced: the ring holds 4096)
STARTUP_S = 30.0  # how long the writer process may take to start (its imports)


class RecordError(PlugworkError):
    """A recording that cannot start (its file cannot be written), or a file that is not one."""


@dataclass(frozen=True)
class RecordingSummary:
    """What a recording holds, as its writer counted it."""

    path: Path | None  # None: a live view only
    messages: dict[str, int]
    cycles: int
    lost_cycles: int
    stopped: str  # why it stopped early ("" when it did not)
    writer_cpu_s: float = 0.0  # the writer process's processor time: what encoding and writing cost

    def said(self) -> str:
        """One sentence: what it holds, or why it stopped."""
        return (f"recorded {self.cycles} cycles to {self.path if self.path is not None else 'the live view'}"
                + (f" ({self.lost_cycles} cycles dropped: the writer fell behind)" if self.lost_cycles else "")
                + (f"; STOPPED EARLY: {self.stopped}" if self.stopped else ""))

    def to_json(self) -> dict:
        """The figures as plain data, and the sentence."""
        return {"path": str(self.path) if self.path is not None else None, "cycles": self.cycles, "lost_cycles": self.lost_cycles,
                "stopped": self.stopped, "messages": self.messages, "writer_cpu_s": self.writer_cpu_s,
                "said": self.said()}


class Recorder:
    """An MCAP file, a live view in Foxglove, or both, and their writer process. `cycle`,
    `robot` and `event` are for the thread that runs the loop. `live`: (host, port) of the
    Foxglove WebSocket server (port 0: any free one; `live_port` says which). `lossless`: wait
    for the writer rather than drop a cycle (an unpaced run). `tf_every`: the link transforms
    every this many cycles (joint states every cycle)."""

    def __init__(self, path: Path | str | None, *, live: tuple[str, int] | None = None, tf_every: int = 10,
                 lossless: bool = True) -> None:
        self.path = Path(path) if path is not None else None
        self.live = live
        if self.path is not None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                with open(self.path, "wb"):  # refused here, before anything runs, if it cannot be written
                    pass
            except OSError as e:
                raise RecordError(f"cannot record to {self.path}: {e.strerror or e}") from None
        self.lossless = lossless
        self.origin_ns = time.time_ns()  # the loop's time 0 on the wall clock: stamps are origin + loop time
        # a process of its own (python -m plugwork.record.writer): it shares nothing with the
        # loop's interpreter, and nothing of the caller's script runs in it again
        self._process = subprocess.Popen([sys.executable, "-m", "plugwork.record.writer"], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE)
        self._to = Connection(os.dup(self._process.stdin.fileno()), readable=False)
        self._from = Connection(os.dup(self._process.stdout.fileno()), writable=False)
        self._status = shared_memory.SharedMemory(create=True, size=512)  # [0]: 1 once stopped; then why
        self._status.buf[0] = 0
        self._stop_flag = self._status.buf  # its first byte, read at each look at the writer
        # what is not a row goes through a queue and a thread: the loop never waits on the pipe
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._feeder = threading.Thread(target=self._feed, name="plugwork-record-feed", daemon=True)
        self._feeder.start()
        self._outbox.put((str(self.path) if self.path is not None else None, live, self.origin_ns,
                          max(1, int(tf_every)), self._status.name))
        self._ring = CycleRing(RING_DOF, RING_ROWS)  # made, and its pages touched, before the loop runs
        self._rings = [self._ring]  # every ring made, removed at the end
        self._outbox.put(("ring", self._ring.name, RING_DOF, RING_ROWS, 0))
        self._models = 0  # models recorded so far (the rows of none before the first)
        self._over = self._behind = False  # each said once
        self._seen_flag = 0
        self._left = 0  # cycles until the writer's state is looked at again
        self.summary: RecordingSummary | None = None
        self.live_port = self._started()

    def _started(self) -> int | None:
        """Wait for the writer to say it runs (the live view's port); refuse if it cannot."""
        ready = self._from.recv() if self._from.poll(STARTUP_S) else {"ready": False, "error": "no answer"}
        if not ready["ready"]:
            self.close()
            if self.path is not None and self.path.is_file() and not self.path.stat().st_size:
                self.path.unlink()  # nothing half-made is left behind
            where = f"a live view on {self.live[0]}:{self.live[1]}" if self.live else f"to {self.path}"
            raise RecordError(f"cannot record {where}: {ready['error']}")
        return ready["port"]

    def _feed(self) -> None:
        while (msg := self._outbox.get()) is not None:
            try:
                self._to.send(msg)
            except OSError:  # the writer is gone: close() says why
                return

    @property
    def stopped(self) -> str:
        """Why the writer stopped early ("" while it writes)."""
        if self._status.buf[0] == 0:
            return ""
        return bytes(self._status.buf[1:]).split(b"\0", 1)[0].decode(errors="replace")

    # the loop's side -----------------------------------------------------------------------
    def robot(self, t: float, robot: RobotModel, pen: str | None = None) -> None:
        """A new model from now on (its description, transforms and joints' names); `pen`:
        the frame that draws (its tip is recorded while the drawing gives a reference)."""
        if robot.dof > self._ring.max_dof:  # the writer takes the old ring's rows, then the new one's
            before = self._ring.written
            self._ring = CycleRing(robot.dof, RING_ROWS)
            self._rings.append(self._ring)
            self._outbox.put(("ring", self._ring.name, robot.dof, RING_ROWS, before))
        self._models += 1
        self._outbox.put(("robot", self._models, t, robot.bodies, robot.name, [j.name for j in robot.joints], pen))
        self._ring.layout(self._models, robot.dof)

    def cycle(self, t: float, joints: np.ndarray, pen: np.ndarray | None = None) -> None:
        """One cycle: `joints` the measured q, v and torque and the commanded torque (4 x dof),
        `pen` the drawing's reference. The writer's state is looked at every CHECK_EVERY
        cycles (every cycle while lossless): the cycle between is four stores."""
        self._left -= 1
        if self._left <= 0 and not self._check():
            return
        self._ring.push(t, joints, pen)

    def _check(self) -> bool:
        """Whether this cycle is to be kept: a model is installed and the writer writes (said
        once when it stopped); lossless, there is room (waited for); else said once when the
        writer has fallen behind."""
        self._left = 1 if self.lossless else CHECK_EVERY
        if not self._models or self._over:
            self._left = 1
            return False
        ring, alive = self._ring, self._process.poll() is None
        if self._stop_flag[0] != self._seen_flag or not alive:
            self._seen_flag = self._stop_flag[0]
            self._over = not alive or self._seen_flag == 2 or self.live is None  # a live view goes on without its file
            why = self.stopped or f"the writer process ended (exit code {self._process.poll()})"
            log.warning("recording stopped: cannot write %s: %s; %s", self.path or "the live view", why,
                        "the robot runs on" if self._over else "the live view and the robot go on")
            if self._over:
                return False
        if ring.full:
            if self.lossless:
                while ring.full and self._process.poll() is None:
                    time.sleep(1e-3)
            elif not self._behind:
                self._behind = True
                log.warning("the recording fell behind the loop: cycles are dropped (%s)", self.path)
        return True

    def event(self, t: float, text: str, topic: str = "/plugwork/events") -> None:
        """One event, as one line for a person or JSON for a script."""
        self._outbox.put(("event", t, topic, text))

    def close(self, timeout: float = 60.0) -> RecordingSummary:
        """Write what is left and the file's summary; stop the writer."""
        if self.summary is not None:
            return self.summary
        self._outbox.put(("stop", self._ring.written))
        self._outbox.put(None)
        done = None
        deadline = time.monotonic() + timeout
        while done is None and time.monotonic() < deadline:
            try:
                if self._from.poll(0.2):
                    done = self._from.recv()
                elif self._process.poll() is not None:
                    break
            except (EOFError, OSError):
                break
        if done is None:  # a writer that died or hangs: say so, never hang
            self._process.kill()
            done = {"messages": {}, "cycles": 0, "lost": 0, "cpu_s": 0.0,
                    "stopped": f"the writer process ended early (exit code {self._process.poll()})"}
        self._process.wait(timeout=5.0)
        self._feeder.join(timeout=1.0)
        for ring in self._rings:
            ring.close(unlink=True)
        self._rings.clear()
        self._status.close()
        self._status.unlink()
        for end in (self._to, self._from, self._process.stdin, self._process.stdout):
            end.close()
        self.summary = RecordingSummary(self.path, done["messages"], done["cycles"], done["lost"], done["stopped"],
                                        done["cpu_s"])
        if self.summary.stopped and not (self._over or self._seen_flag):
            log.warning("recording stopped: cannot write %s: %s; the robot runs on", self.path, self.summary.stopped)
        return self.summary


def dumps_event(kind: str, message: str, **data) -> str:
    """An event as the recording keeps it: one JSON object, its kind and its sentence first."""
    return json.dumps({"event": kind, "message": message, **data}, default=str)
