"""`plugwork bench reconfigure`: from a change on the bus to the first re-shaped cycle."""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..assembly import Assembly, Mounted, plugged, unplugged
from ..assembly.random_trees import random_assembly_of_size
from ..bus.slave.virtual import build_virtual_bus
from ..catalog import Catalog, load_catalog
from ..control import PAPER_STACK
from ..control.controller import warm_up
from ..examples import load_example
from ..model import build_robot
from ..runtime import ControllerPlugin, Runtime
from ..sim.rig import VirtualRig
from .timing import median_seconds

PHASES = ("read", "discover", "model", "write", "reshape", "total")


def _reconfigure(catalog, assembly, change, out: Path, repeat: int, how: str = "insert") -> dict[str, float]:
    """Median phase times of `repeat` hot-plugs (insertions or plugs) into a running robot,
    and how many Pinocchio Data each made for the runtime's model."""
    samples: dict[str, list[float]] = {k: [] for k in (*PHASES, "data")}
    real = pin.Model.createData
    made: list = []
    pin.Model.createData = lambda model: made.append(model) or real(model)
    try:
        for i in range(repeat):
            rig = VirtualRig(assembly, catalog)
            rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK)], out=out / f"run{i}").start()
            rt.run(0.05)
            getattr(rig, how)(*change)
            while len(rt.reconfigurations) < 2:
                rt.cycle()
            rec = rt.reconfigurations[-1]
            assert rec.ok, rec.reason
            for k in PHASES:
                samples[k].append(rec.phases_ms[k])
            samples["data"].append(sum(m is rt.robot.dynamics.model for m in made))
            made.clear()
    finally:
        pin.Model.createData = real
    return {k: statistics.median(v) for k, v in samples.items()}


def _free_joint_connector(catalog: Catalog, assembly: Assembly, module: str) -> tuple[str, str]:
    """A free output connector of the assembly that `module` mates with (the last one found)."""
    desc = catalog.by_name(module)
    used = {(m.parent, m.connector) for m in assembly.modules}
    found = None
    for m in assembly.modules:
        for c in catalog.by_name(m.module).outputs:
            if (m.name, c.name) not in used and c.mates_with(desc.input):
                found = (m.name, c.name)
    if found is None:
        raise RuntimeError(f"no free connector for {module} on {assembly.name}")
    return found


def _jitter(catalog, seconds: float) -> tuple[float, float, int]:
    rig = VirtualRig(load_example("arm4_pen"), catalog)
    rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK)], realtime=True).start()
    rt.run(seconds)
    jitter = rt.stats.jitter_us(rt.period)
    return float(np.percentile(jitter, 99)), float(np.median(jitter)), rt.stats.overruns


def bench_reconfigure(args) -> dict[str, tuple[float, str]]:
    """`plugwork bench reconfigure`: hot-plugs into running robots, phase by phase."""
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
    out["data_per_hotplug"] = (max(arm4["data"], arm7["data"]), "Pinocchio Data made for the new model")
    tree100 = random_assembly_of_size(catalog, 100)
    with tempfile.TemporaryDirectory() as tmp:
        tree = _reconfigure(catalog, tree100, ("extra", "joint_elbow_m", *_free_joint_connector(catalog, tree100, "joint_elbow_m")),
                            Path(tmp), max(3, repeat // 3), how="plug")
    snapshot = build_virtual_bus(tree100, catalog).snapshot()
    model_ms = median_seconds(lambda: build_robot(snapshot, catalog), max(5, repeat)) * 1e3
    out["reconfigure_ms_tree100"] = (tree["total"], "ms (a joint plugged into a 100-slave tree)")
    out["model_ms_tree100_warm"] = (model_ms, "ms (snapshot -> model, the same tree before the plug)")
    out["reconfigure_over_model_tree100"] = (tree["total"] / model_ms, "x")
    out["watch_period_ms"] = (1000.0 / 5.0, "ms")
    p99, median, overruns = _jitter(catalog, 2.0)
    out["loop_jitter_us_p99"] = (p99, "us")
    out["loop_jitter_us_median"] = (median, "us")
    out["loop_overruns_2s"] = (float(overruns), "cycles")
    return out
