"""From a new bus snapshot to a new robot model, phase by phase; then its versioned folder.

The two are separate steps: on a hot-plug the runtime re-shapes the controller with the new
model first and writes the files once control has resumed (the files are the record of
what runs, not something the loop needs)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from ..bus.snapshot import BusSnapshot
from ..catalog import Catalog, group_modules
from ..documents import publish_version
from ..model import RobotModel, model_robot
from ..topology import reconstruct


@dataclass
class Rebuild:
    """A new model and the snapshot it is of, with the phases' times."""

    robot: RobotModel
    snapshot: BusSnapshot
    phases_ms: dict[str, float] = field(default_factory=dict)


def rebuild(
    snapshot: BusSnapshot, catalog: Catalog, mounts: dict[int, float], name: str, before_native=None, units=None,
) -> Rebuild:
    """The model of `snapshot`, nothing written. Raises PlugworkError when the bus holds
    something that cannot be modelled."""
    clock = time.perf_counter
    t0 = clock()
    network = reconstruct(snapshot)
    modules = group_modules(network, catalog, mounts)
    t1 = clock()
    robot = model_robot(network, modules, name, before_native, units)
    t2 = clock()
    robot.collision_shapes  # the controller's self-collision pairs, made here rather than on the loop's thread
    return Rebuild(robot, snapshot, {"discover": (t1 - t0) * 1e3, "model": (t2 - t1) * 1e3,
                                     "collisions": (clock() - t2) * 1e3})


def version_folder(out: Path, version: int, robot: RobotModel) -> Path:
    """Where version `version` of this robot is written."""
    return Path(out) / f"v{version:03d}_{robot.dof}dof"


def publish(result: Rebuild, out: Path, version: int) -> tuple[Path, float]:
    """Write the model's files, and the snapshot they are of, as version `version` of `out`
    (whole or not at all). Returns the folder and the milliseconds it took."""
    t0 = time.perf_counter()
    folder = version_folder(out, version, result.robot)
    publish_version(out, folder.name, {**result.robot.files(), "snapshot.json": result.snapshot.to_json()})
    return folder, (time.perf_counter() - t0) * 1e3
