"""From a new bus snapshot to a new robot model, phase by phase, into a new versioned folder."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from ..documents import publish_version
from ..bus.snapshot import BusSnapshot
from ..catalog import Catalog, group_modules
from ..model import RobotModel, model_robot
from ..topology import reconstruct


@dataclass
class Rebuild:
    robot: RobotModel
    folder: Path | None
    phases_ms: dict[str, float] = field(default_factory=dict)


def rebuild(
    snapshot: BusSnapshot, catalog: Catalog, mounts: dict[int, float], out: Path | None, version: int, name: str,
    before_native=None, units=None,
) -> Rebuild:
    """Raises PlugworkError when the bus holds something that cannot be modelled; then no
    file is written and nothing of an earlier version is touched."""
    phases: dict[str, float] = {}
    clock = time.perf_counter
    t0 = clock()
    network = reconstruct(snapshot)
    modules = group_modules(network, catalog, mounts)
    t1 = clock()
    phases["discover"] = (t1 - t0) * 1e3
    robot = model_robot(network, modules, name, before_native, units)
    files = robot.files()
    t2 = clock()
    phases["model"] = (t2 - t1) * 1e3
    folder = None
    if out is not None:
        folder = publish_version(out, f"v{version:03d}_{robot.dof}dof", {**files, "snapshot.json": snapshot.to_json()})
        phases["write"] = (clock() - t2) * 1e3
    return Rebuild(robot, folder, phases)
