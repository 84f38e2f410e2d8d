"""`plugwork bench reconfigure`: from a change on the bus to the first re-shaped cycle."""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

import numpy as np

from ..bus.assembly import Mounted, plugged, unplugged
from ..catalog import load_catalog
from ..control import PAPER_STACK
from ..control.controller import warm_up
from ..examples import load_example
from ..runtime import ControllerPlugin, Runtime
from ..sim.rig import VirtualRig

PHASES = ("read", "discover", "model", "write", "reshape", "total")


def _reconfigure(catalog, assembly, insert, out: Path, repeat: int) -> dict[str, float]:
    """Median phase times of `repeat` hot-plug insertions into a running robot."""
    samples: dict[str, list[float]] = {k: [] for k in PHASES}
    for i in range(repeat):
        rig = VirtualRig(assembly, catalog)
        rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK)], out=out / f"run{i}").start()
        rt.run(0.05)
        rig.insert(*insert)
        while len(rt.reconfigurations) < 2:
            rt.cycle()
        rec = rt.reconfigurations[-1]
        assert rec.ok, rec.reason
        for k in PHASES:
            samples[k].append(rec.phases_ms[k])
    return {k: statistics.median(v) for k, v in samples.items()}


def _jitter(catalog, seconds: float) -> tuple[float, float, int]:
    rig = VirtualRig(load_example("arm4_pen"), catalog)
    rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK)], realtime=True).start()
    rt.run(seconds)
    jitter = rt.stats.jitter_us(rt.period)
    return float(np.percentile(jitter, 99)), float(np.median(jitter)), rt.stats.overruns


def bench_reconfigure(args) -> dict[str, tuple[float, str]]:
    repeat = args.repeat or 10
    warm_up()
    catalog = load_catalog()
    out: dict[str, tuple[float, str]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        arm4 = _reconfigure(catalog, load_example("arm4_pen"), ("extra", "joint_elbow_m", "fore_link", "output"),
                            Path(tmp) / "4to5", repeat)
        # the 7-DOF arm without its last joint: the gripper straight on j6; then j7 goes back in
        arm6 = plugged(unplugged(load_example("arm7_gripper"), "j7"),
                       Mounted(name="gripper", module="gripper", parent="j6", connector="output"))
        arm7 = _reconfigure(catalog, arm6, ("j7", "joint_straight_m", "j6", "output"), Path(tmp) / "6to7", repeat)
    out["reconfigure_ms_4to5"] = (arm4["total"], "ms")
    for k in PHASES[:-1]:
        out[f"reconfigure_ms_4to5_{k}"] = (arm4[k], "ms")
    out["reconfigure_ms_arm7"] = (arm7["total"], "ms")
    out["watch_period_ms"] = (1000.0 / 5.0, "ms")
    p99, median, overruns = _jitter(catalog, 2.0)
    out["loop_jitter_us_p99"] = (p99, "us")
    out["loop_jitter_us_median"] = (median, "us")
    out["loop_overruns_2s"] = (float(overruns), "cycles")
    return out
