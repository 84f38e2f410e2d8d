"""The recording's writer process: takes the loop's rows from shared memory, encodes them as
ROS 2 messages (CDR, with mcap-ros2-support's encoder), writes them (mcap) and serves them
live (foxglove-sdk's WebSocket server). A process of its own, so that encoding and serving
never hold the interpreter the loop runs in."""

from __future__ import annotations

import os
import sys
import time
from multiprocessing.connection import Connection
from typing import Any, Callable

import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer
# mcap-ros2-support's own Writer cannot give a channel metadata, which the ros2 profile
# requires (offered_qos_profiles): its CDR encoder with mcap's Writer instead
from mcap_ros2._dynamic import serialize_dynamic

from ..model.urdf import write_urdf
from .frames import LinkFrames
from .messages import SCHEMAS, TOPICS, qos
from .ring import CycleRing, attach

#: compressed and written at once: what a killed run loses at most (about 2 s of a 7-DOF arm)
CHUNK_BYTES = 256 * 1024
POLL_S = 0.02  # how often the writer looks for new rows


class _McapSink:
    """The MCAP file: schemas and channels registered once, each with its QoS."""

    def __init__(self, file, origin_ns: int, tf_every: int) -> None:
        self.file = file
        self.mcap = Writer(file, chunk_size=CHUNK_BYTES)
        self.mcap.start(profile="ros2", library="plugwork")
        self.mcap.add_metadata("plugwork", {"time_origin_unix_ns": str(origin_ns), "tf_every": str(tf_every)})
        self._channels: dict[str, int] = {}
        for name, text in SCHEMAS.items():
            schema = self.mcap.register_schema(name, SchemaEncoding.ROS2, text.encode())
            for topic, (kind, latched) in TOPICS.items():
                if kind == name:
                    self._channels[topic] = self.mcap.register_channel(
                        topic, MessageEncoding.CDR, schema, {"offered_qos_profiles": qos(latched)})

    def write(self, topic: str, ns: int, sequence: int, data: bytes) -> None:
        """One encoded message."""
        self.mcap.add_message(self._channels[topic], log_time=ns, publish_time=ns, sequence=sequence, data=data)

    def finish(self) -> None:
        """The summary at the end, and the file closed."""
        self.mcap.finish()
        self.file.close()


class _LiveSink:
    """The same messages live, on a Foxglove WebSocket server (foxglove-sdk); latched topics
    (the description, the fixed transforms) again every LATCH_S for a viewer that comes late."""

    LATCH_S = 1.0

    def __init__(self, host: str, port: int) -> None:
        import foxglove

        self._context = foxglove.Context()
        self.server = foxglove.start_server(name="plugwork", host=host, port=port, context=self._context)
        self.port = self.server.port
        self._channels = {topic: foxglove.Channel(topic, schema=foxglove.Schema(name=kind, encoding="ros2msg",
                                                                                 data=SCHEMAS[kind].encode()),
                                                  message_encoding="cdr", context=self._context)
                          for topic, (kind, _) in TOPICS.items()}
        self._latched: dict[str, bytes] = {}
        self._last = time.monotonic()

    def write(self, topic: str, ns: int, sequence: int, data: bytes) -> None:
        """One encoded message, to every viewer subscribed."""
        self._channels[topic].log(data, log_time=ns)
        if TOPICS[topic][1]:
            self._latched[topic] = data

    def tick(self) -> None:
        """The latched topics again, every LATCH_S."""
        if time.monotonic() - self._last >= self.LATCH_S:
            self._last = time.monotonic()
            for topic, data in self._latched.items():
                self._channels[topic].log(data, log_time=time.time_ns())

    def finish(self) -> None:
        """Stop serving."""
        self.server.stop()


class _Bag:
    """Encodes each message once (CDR) for every sink: stamped origin + loop time."""

    def __init__(self, sinks: list, origin_ns: int, tf_every: int, failed: Callable[[OSError], None]) -> None:
        self.sinks, self.origin_ns, self.tf_every, self._failed = sinks, origin_ns, tf_every, failed
        self.counts = {topic: 0 for topic in TOPICS}
        self.cycles = 0
        self._encode: dict[str, Callable[[Any], bytes]] = {name: serialize_dynamic(name, text)[name]
                                                           for name, text in SCHEMAS.items()}
        self.models: dict[int, tuple[list[str], LinkFrames, str | None]] = {}  # number -> joints, links, pen
        self._pen_before: np.ndarray | None = None  # the drawing's last reference, for the tip it leads to

    def _stamp(self, t: float) -> tuple[int, dict]:
        ns = self.origin_ns + int(round(t * 1e9))
        return ns, {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}

    def write(self, topic: str, t: float, message: dict, sequence: int = 0) -> None:
        """One message on a topic of messages.TOPICS."""
        if not self.sinks:
            return
        ns, _ = self._stamp(t)
        data = self._encode[TOPICS[topic][0]](message)
        for sink in list(self.sinks):
            try:
                sink.write(topic, ns, sequence, data)
            except OSError as e:  # a full disk: the file stops, the live view goes on
                self.sinks.remove(sink)
                self._failed(e)
        self.counts[topic] += 1

    def _header(self, t: float, frame: str = "") -> dict:
        return {"stamp": self._stamp(t)[1], "frame_id": frame}

    def _tf(self, t: float, transforms) -> dict:
        stamp = self._stamp(t)[1]
        return {"transforms": [
            {"header": {"stamp": stamp, "frame_id": parent}, "child_frame_id": child,
             "transform": {"translation": dict(zip("xyz", p.tolist())), "rotation": dict(zip("xyzw", r.tolist()))}}
            for parent, child, p, r in transforms]}

    def _point(self, t: float, topic: str, frames: LinkFrames, p: np.ndarray) -> None:
        self.write(topic, t, {"header": self._header(t, frames.root), "point": dict(zip("xyz", p.tolist()))})

    def robot(self, number: int, t: float, bodies, name: str, joints: list[str], pen: str | None) -> None:
        """Model `number`: its description and fixed transforms now, its rows' joints."""
        frames = LinkFrames(bodies)
        self.models[number] = (joints, frames, pen)
        self.write("/robot_description", t, {"data": write_urdf(bodies, name)})
        self.write("/tf_static", t, self._tf(t, frames.fixed()))

    def rows(self, number: int, rows: np.ndarray) -> None:
        """Cycles of model `number`: joint states and commands each, /tf every tf_every-th,
        and the drawing's reference with the tip it took the pen to (measured a cycle later)."""
        joints, frames, pen = self.models[number]
        ts, qs, vs, taus, cmds, pens = CycleRing.fields(rows, len(joints))
        for k in range(len(rows)):
            t, q = float(ts[k]), qs[k]
            header = self._header(t)
            self.write("/joint_states", t, {"header": header, "name": joints, "position": q.tolist(),
                                            "velocity": vs[k].tolist(), "effort": taus[k].tolist()}, self.cycles)
            self.write("/plugwork/joint_commands", t, {"header": header, "name": joints, "position": [],
                                                       "velocity": [], "effort": cmds[k].tolist()}, self.cycles)
            if self.cycles % self.tf_every == 0:
                self.write("/tf", t, self._tf(t, frames.moving(q)))
            if self._pen_before is not None and pen:
                self._point(t, "/plugwork/drawing/tip", frames, frames.position(pen, q))
            self._pen_before = None if np.isnan(pens[k, 0]) else pens[k]
            if self._pen_before is not None:
                self._point(t, "/plugwork/drawing/reference", frames, self._pen_before)
            self.cycles += 1


def run_writer(inbox: Connection, reply: Connection) -> None:
    """The process's main. The first message says what to write: (path or None, (host, port)
    of the live view or None, time origin, tf_every, status block); the reply says whether it
    could start (and the live view's port). Then, until "stop", rows are taken every POLL_S and the inbox
    acted on: ("ring", name, max DOF, capacity, rows of the ring before to take first),
    ("robot", number, t, bodies, name, joints, pen), ("event", t, topic, text), ("stop",
    rows of the ring). Rows of a model whose message has not come yet wait for it. If the
    loop's process ends without a stop, the file is finished with what the ring holds. A
    disk that fails stops the file: the status block's first byte 1 (2: a defect stopped
    everything, the live view too), then why (the loop says it once)."""
    path, live, origin_ns, tf_every, status_name = inbox.recv()
    status = attach(status_name)
    ring: CycleRing | None = None
    waiting: list[np.ndarray] = []  # rows taken, not yet written
    lost, failed = 0, ""
    sinks: list = []
    try:
        if path is not None:
            sinks.append(_McapSink(open(path, "wb"), origin_ns, tf_every))
        if live is not None:
            sinks.append(_LiveSink(*live))
    except Exception as e:  # noqa: BLE001 - said to the recorder, which refuses to start
        reply.send({"ready": False, "error": f"{type(e).__name__}: {e}"})
        return
    reply.send({"ready": True, "port": sinks[-1].port if live is not None else None})
    bag = _Bag(sinks, origin_ns, tf_every, lambda e: fail(e))

    def take(upto: int | None = None) -> None:
        nonlocal lost
        if ring is not None:
            rows, n = ring.take(upto)
            lost += n
            if len(rows):
                waiting.append(rows)
        write_known()

    def write_known() -> None:
        """The rows taken whose model is known, in order; the rest wait."""
        if not waiting:
            return
        rows = np.concatenate(waiting)
        waiting.clear()
        numbers = CycleRing.models(rows)
        cuts = np.flatnonzero(np.diff(numbers)) + 1
        for start, end in zip((0, *cuts), (*cuts, len(rows))):
            number = int(numbers[start])
            if number not in bag.models:
                waiting.append(rows[start:])
                return
            if bag.sinks:
                bag.rows(number, rows[start:end])

    def fail(e: BaseException) -> None:
        nonlocal failed
        failed = e.strerror if isinstance(e, OSError) and e.strerror else f"{type(e).__name__}: {e}"
        said = failed.encode()[: status.size - 2]
        status.buf[1:1 + len(said)] = said
        status.buf[0] = 1

    while True:
        try:
            msg = inbox.recv() if inbox.poll(POLL_S) else None
        except (EOFError, OSError):  # the loop's process is gone (killed, crashed): finish what it left
            msg = ("stop", None)
        try:
            if live is not None:
                sinks[-1].tick()
            if msg is None:
                take()
                continue
            kind = msg[0]
            if kind == "ring":
                _, name, max_dof, capacity, before = msg
                take(before)  # what the ring before holds
                if ring is not None:
                    ring.close()
                ring = CycleRing(max_dof, capacity, name)
            elif kind == "robot":
                bag.robot(*msg[1:])
                write_known()
            elif kind == "event":
                take()
                _, t, topic, text = msg
                bag.write(topic, t, {"data": text})
            elif kind == "stop":
                take(msg[1])
                break
        except Exception as e:  # noqa: BLE001 - a defect: the recording stops, the robot never
            waiting.clear()
            bag.sinks.clear()
            if not failed:
                fail(e)
            status.buf[0] = 2  # nothing is written any more, live or not
    for sink in bag.sinks:
        try:
            sink.finish()
        except OSError as e:
            if not failed:
                fail(e)
    if ring is not None:
        ring.close()
    status.close()
    try:
        reply.send({"messages": bag.counts, "cycles": bag.cycles, "lost": lost, "stopped": failed,
                    "cpu_s": time.process_time()})
    except OSError:  # nobody to tell
        pass


if __name__ == "__main__":  # python -m plugwork.record.writer, started by recorder.Recorder
    inbox, reply = Connection(os.dup(0), writable=False), Connection(os.dup(1), readable=False)
    os.dup2(2, 1)  # anything printed goes to stderr, never into the reply
    sys.stdout = sys.stderr
    run_writer(inbox, reply)
