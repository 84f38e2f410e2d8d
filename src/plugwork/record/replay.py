"""A recording read back: what it holds, in words, and its drawings plotted as the demo plots them."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from .recorder import RecordError

_NS = 1e-9


@dataclass
class DrawingTrace:
    """One drawing: the pen's reference while it was down and where each took the tip (base frame, m)."""

    start: float  # recording time (s)
    reference: list = field(default_factory=list)
    tip: list = field(default_factory=list)

    def errors_mm(self) -> np.ndarray:
        """x-y error of each reference against the tip it led to (mm)."""
        n = min(len(self.reference), len(self.tip))
        return np.linalg.norm(np.asarray(self.tip[:n])[:, :2] - np.asarray(self.reference[:n])[:, :2], axis=1) * 1e3


@dataclass
class Replay:
    """What a plugwork recording holds (times in s from the loop's 0)."""

    path: Path
    counts: dict[str, int]
    duration_s: float
    cycles: int
    cycle_gaps: int  # joint states missing between the first and the last (cycles the loop recorded none of)
    models: list[tuple[float, int]]  # (time, DOF) of each robot description
    events: list[tuple[float, str, str]]  # (time, kind, sentence)
    drawings: list[DrawingTrace]
    complete: bool = True  # False: the file ends early (its writer did not finish it); what it holds is read

    def summary(self) -> str:
        """The recording for a person."""
        lines = [f"{self.path}: {self.duration_s:.2f} s, {self.cycles} cycles of joint states"
                 + (f", {self.cycle_gaps} missing" if self.cycle_gaps else ", none missing")
                 + ("" if self.complete else "; THE FILE ENDS EARLY (not finished by its writer): what it holds up to there")]
        lines += [f"  {topic:<30} {n:>8} messages" for topic, n in self.counts.items() if n]
        lines += [f"  model at {t:8.3f} s: {dof} DOF" for t, dof in self.models]
        lines += [f"  {t:8.3f} s  {said}" for t, _, said in self.events]
        for d in self.drawings:
            e = d.errors_mm()
            figures = f"x-y error max {e.max():.2f} mm, RMS {np.sqrt(np.mean(e ** 2)):.2f} mm" if e.size else "pen never down"
            lines.append(f"  drawing at {d.start:.2f} s: {len(d.reference)} samples with the pen down, {figures}")
        return "\n".join(lines)

    def to_json(self) -> dict:
        """The same as plain data."""
        return {"path": str(self.path), "complete": self.complete, "counts": self.counts, "duration_s": self.duration_s, "cycles": self.cycles,
                "cycle_gaps": self.cycle_gaps, "models": [{"time": t, "dof": d} for t, d in self.models],
                "events": [{"time": t, "event": k, "message": m} for t, k, m in self.events],
                "drawings": [{"start": d.start, "samples": len(d.reference),
                              "max_xy_error_mm": float(d.errors_mm().max()) if d.reference else None}
                             for d in self.drawings]}


def read_recording(path: Path | str) -> Replay:
    """Read a recording (a RecordError names the file when it is not one)."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            try:
                reader = make_reader(f, decoder_factories=[DecoderFactory()])
                return _read(path, reader.iter_decoded_messages(log_time_order=True), _origin(reader.iter_metadata()))
            except InvalidMagic:
                raise
            except McapError:  # no summary at its end (a run that was killed): read it from the start
                f.seek(0)
                return _read(path, _until_cut(f), None)
    except OSError as e:
        raise RecordError(f"cannot read {path}: {e.strerror or e}") from None
    except (McapError, ValueError, KeyError) as e:
        raise RecordError(f"{path} is not a readable MCAP recording: {type(e).__name__}: {e}") from None


def _until_cut(f) -> Iterator:
    """The records of a file that ends early, in file order, up to where it ends: its
    metadata, and its messages decoded as the seeking reader gives them."""
    schemas, channels, decoders, factory = {}, {}, {}, DecoderFactory()
    try:
        for record in StreamReader(f, skip_magic=False).records:
            if isinstance(record, Metadata):
                yield record
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                schema = schemas[channel.schema_id]
                decode = decoders.get(channel.id)
                if decode is None:
                    decode = decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
                yield schema, channel, record, decode(record.data)
    except (EndOfFile, McapError):
        return


def _read(path: Path, messages, origin: int | None) -> Replay:
    counts: dict[str, int] = {}
    models, events, drawings = [], [], []
    seqs: list[int] = []
    first = last = None
    drawing: DrawingTrace | None = None
    complete = origin is not None
    for item in messages:
        if not isinstance(item, tuple):  # a cut file's metadata record
            origin = int(item.metadata.get("time_origin_unix_ns", 0))
            continue
        _, channel, message, ros = item
        t = (message.log_time - (origin or 0)) * _NS
        topic = channel.topic
        counts[topic] = counts.get(topic, 0) + 1
        first = t if first is None else first
        last = t
        if topic == "/joint_states":
            seqs.append(message.sequence)
        elif topic == "/robot_description":
            models.append((t, ros.data.count('type="revolute"') + ros.data.count('type="prismatic"')))
        elif topic in ("/plugwork/events", "/plugwork/service/events"):
            e = json.loads(ros.data)
            events.append((t, e.get("event", ""), e.get("message", ros.data)))
            if e.get("event") == "drawing_started":
                drawing = DrawingTrace(t)
                drawings.append(drawing)
            elif e.get("event") == "drawing_ended":
                drawing = None
        elif topic.startswith("/plugwork/drawing/") and drawing is not None:
            p = ros.point
            (drawing.reference if topic.endswith("reference") else drawing.tip).append((p.x, p.y, p.z))
    seq = np.asarray(seqs)
    gaps = int(seq[-1] - seq[0] + 1 - len(seq)) if len(seq) else 0
    return Replay(path, counts, (last - first) if first is not None else 0.0, len(seq), gaps, models, events, drawings,
                  complete)


def _origin(metadata) -> int:
    for record in metadata:
        if record.name == "plugwork":
            return int(record.metadata.get("time_origin_unix_ns", 0))
    return 0


def plot_drawings(replay: Replay, path: Path) -> None:
    """Each drawing's reference and pen trace in the base frame's x-y plane, and its x-y
    error over time (the demo's figure, from the recording alone)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [d for d in replay.drawings if d.reference]
    if not runs:
        raise RecordError(f"{replay.path} holds no drawing to plot")
    fig, axes = plt.subplots(len(runs), 2, figsize=(12.0, 5.0 * len(runs)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.0, 1.25]})
    for (ax, ax_err), d in zip(axes, runs):
        ref, tip = np.asarray(d.reference) * 1e3, np.asarray(d.tip) * 1e3
        e = d.errors_mm()
        ax.plot(ref[:, 0], ref[:, 1], ".", ms=1.0, color="0.35", label="reference (pen down)")
        ax.plot(tip[:, 0], tip[:, 1], ".", ms=1.0, color="tab:blue",
                label=f"pen: max {e.max():.2f} mm, RMS {np.sqrt(np.mean(e ** 2)):.2f} mm")
        ax.set_aspect("equal")
        ax.set_xlabel("x, base frame [mm]")
        ax.set_ylabel("y, base frame [mm]")
        ax.set_title(f"drawing at {d.start:.1f} s: reference and pen trace")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=8, frameon=False, markerscale=8)
        ax_err.plot(np.arange(len(e)) * 1e-3, e, lw=0.8, color="tab:blue")
        ax_err.set_xlabel("pen-down samples [s at 1 kHz]")
        ax_err.set_ylabel("x-y error [mm]")
        ax_err.set_title("x-y error over the pen-down samples")
        ax_err.set_ylim(bottom=0)
        ax_err.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
