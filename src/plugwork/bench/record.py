"""`plugwork bench record`: what recording costs the loop, and how large a recording grows.

One real-time run of the 7-DOF arm (arm7_gripper), its loop paced to the wall clock at 1 kHz,
alternating half seconds with the recording handed each cycle and half seconds without
(the same runtime, the same plugins): the loop's compute time per cycle with and without
(the median of each pair's difference, which a machine's drift does not bias), the time the
loop spends handing a cycle over, and the file's size per minute recorded.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from ..catalog import load_catalog
from ..control import PAPER_STACK
from ..control.controller import warm_up
from ..examples import load_example
from ..record import recording
from ..runtime import ControllerPlugin, Plugin, Runtime
from ..runtime.priority import realtime
from ..sim.rig import VirtualRig

SEGMENT_S = 0.5  # seconds on, then off, and again


class _Switch(Plugin):
    """A recording handed the cycles only while `on` (its models always)."""

    def __init__(self, inner: Plugin) -> None:
        self.inner, self.on = inner, False
        self.spent: list[float] = []  # seconds each handing-over took

    def start(self, rt: Runtime) -> None:
        self.inner.start(rt)

    def reshape(self, rt: Runtime) -> None:
        self.inner.reshape(rt)

    def stop(self, rt: Runtime) -> None:
        self.inner.stop(rt)

    def observe(self, rt: Runtime, t: float) -> None:
        if self.on:
            t0 = time.perf_counter()
            self.inner.observe(rt, t)
            self.spent.append(time.perf_counter() - t0)


def bench_record(args) -> dict[str, tuple[float, str]]:
    """`plugwork bench record`: the loop's cost per cycle with recording on, against off."""
    pairs = args.repeat or 20
    warm_up()
    catalog = load_catalog()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        rig = VirtualRig(load_example("arm7_gripper"), catalog)
        switch = _Switch(recording(path))
        rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK), switch], realtime=True)
        spent: dict[bool, list] = {True: [], False: []}
        overruns = {True: 0, False: 0}
        with realtime():
            rt.start()
            rt.run(0.5)  # settle in
            for k in range(2 * pairs):
                switch.on = k % 2 == 0
                before, n = rt.stats.overruns, len(rt.stats.cycle_s)
                rt.run(SEGMENT_S)
                spent[switch.on].append(np.asarray(list(rt.stats.cycle_s)[n:]) * 1e6)
                overruns[switch.on] += rt.stats.overruns - before
            rt.stop()
        summary = switch.inner.summary
        size_mb = path.stat().st_size / 1e6
    paired = [np.mean(a) - np.mean(b) for a, b in zip(spent[True], spent[False])]
    on, off = (np.concatenate(spent[x]) for x in (True, False))
    minutes = summary.cycles * rt.period / 60.0
    return {
        "record_overhead_us_per_cycle": (float(np.median(paired)), f"us (compute time per cycle, on - off: median of "
                                                                   f"{pairs} pairs of {SEGMENT_S:g} s)"),
        "record_handover_us_median": (float(np.median(switch.spent) * 1e6), "us (the loop's own work per cycle recorded)"),
        "record_handover_us_p99": (float(np.percentile(switch.spent, 99) * 1e6), "us"),
        "cycle_us_median_on": (float(np.median(on)), "us"),
        "cycle_us_median_off": (float(np.median(off)), "us"),
        "cycle_us_p99_on": (float(np.percentile(on, 99)), "us"),
        "cycle_us_p99_off": (float(np.percentile(off, 99)), "us"),
        "overruns_on": (float(overruns[True]), f"cycles of {len(on)}"),
        "overruns_off": (float(overruns[False]), f"cycles of {len(off)}"),
        "mcap_mb_per_min": (size_mb / minutes, "MB per minute recorded (7 DOF, 1 kHz joint states, /tf at 100 Hz)"),
        "writer_cpu_fraction": (summary.writer_cpu_s / (summary.cycles * rt.period), "of one core while recording"),
        "lost_cycles": (float(summary.lost_cycles), "cycles"),
    }
