"""Where the demo's robot is: the virtual rig in this process, or an emulated robot behind SOEM.

Both give the runtime its backend and the demo a person's hands: the pen guided by hand, a
module plugged in or out, and a look at where the pen truly is (to say how well a point was
taught). Behind SOEM the robot is plugwork's ESC emulator in a network namespace, a veth
pair away, with its MuJoCo twin in lockstep; the person acts through its control socket.
"""

from __future__ import annotations

import json
import tempfile
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import yaml

from ..assembly import Assembly
from ..catalog import Catalog
from ..errors import PlugworkError
from ..sim import PlantConfig
from ..sim.rig import VirtualRig

#: the drives' process-data watchdog behind SOEM (ms): the demo's loop is unpaced, and it
#: stops cycling while it plans a drawing or fits what it identified (a paced loop keeps 50 ms)
WATCHDOG_MS = 5000
#: SOEM's patience with the Python emulator (µs): it answers in milliseconds, hardware in microseconds
CYCLE_TIMEOUT_US = 20_000


class RigWorld:
    """The virtual rig: bus, plant and the person's hands in this process."""

    where = "the virtual bus"

    def __init__(self, assembly: Assembly, catalog: Catalog, plant: PlantConfig) -> None:
        self.backend = self.rig = VirtualRig(assembly, catalog, plant)

    def hand(self, target: np.ndarray | None) -> None:
        """A person's hand guides the pen's tip to `target` (base frame, m), or lets go (None)."""
        self.rig.hand(target)

    def tip(self, site: str) -> np.ndarray:
        """Where `site` truly is (base frame, m): what no sensor says."""
        return self.rig.plant.site_pose(site)[:3, 3]

    def insert(self, label: str, module: str, parent: str, connector: str) -> None:
        """A person inserts a module between a connector and what hangs there."""
        self.rig.insert(label, module, parent, connector)

    def reassemble(self, assembly: Assembly) -> None:
        """A person takes the robot back to `assembly` (a module out again)."""
        self.rig.reassemble(assembly)

    def close(self) -> None:
        """Nothing to take down: the rig lives in this process."""


class EmulatedWorld:
    """The same robot behind a real master (root: a network namespace and raw sockets)."""

    where = "an emulated EtherCAT bus, through SOEM"

    def __init__(self, assembly: Assembly, catalog: Catalog, plant: PlantConfig) -> None:
        from ..bus.master.soem import catalog_backend, frame_patience
        from .netns import EMULATOR_RET_US, emulated_link, skip_reason

        reason = skip_reason()
        if reason:
            raise PlugworkError(f"demo --over-soem: {reason}")
        self._stack = ExitStack()
        try:
            self._tmp = Path(self._stack.enter_context(tempfile.TemporaryDirectory(prefix="plugwork-demo-")))
            path = self._write("assembly.yaml", assembly.model_dump(mode="json"))
            plant_arg = self._write("plant.yaml", plant.overrides) if plant.overrides else plant.profile
            self.link = self._stack.enter_context(emulated_link(
                "--assembly", str(path), "--plant", str(plant_arg), "--lockstep",
                "--model-error", plant.model_error.model_dump_json(), *(["--drive-loop"] if plant.drive_loop else [])))
            self._stack.enter_context(frame_patience(EMULATOR_RET_US))
            self.backend = catalog_backend(self.link.iface, catalog, cycle_timeout_us=CYCLE_TIMEOUT_US,
                                           watchdog_ms=WATCHDOG_MS)
            self._stack.callback(self.backend.close)
        except BaseException:
            self._stack.close()
            raise

    def _write(self, name: str, data) -> Path:
        path = self._tmp / name
        path.write_text(yaml.safe_dump(data))
        return path

    def _send(self, text: str) -> str:
        reply = self.link.send(text)
        if reply.startswith("error"):
            raise PlugworkError(f"demo --over-soem: the emulator refused {text.split()[0]!r}: {reply}")
        return reply

    def hand(self, target: np.ndarray | None) -> None:
        """As RigWorld.hand, on the emulator's twin."""
        self._send("hand ee_A off" if target is None else "hand ee_A " + " ".join(f"{x:.9f}" for x in target))

    def tip(self, site: str) -> np.ndarray:
        """As RigWorld.tip, from the emulator's twin."""
        return np.array(json.loads(self._send(f"tip {site}")))

    def insert(self, label: str, module: str, parent: str, connector: str) -> None:
        """As RigWorld.insert, on the emulated bus."""
        self._send(f"insert {label} {module} {parent} {connector}")

    def reassemble(self, assembly: Assembly) -> None:
        """As RigWorld.reassemble, on the emulated bus."""
        self._send(f"reassemble {self._write('reassembled.yaml', assembly.model_dump(mode='json'))}")

    def close(self) -> None:
        """The master closed (the slaves back in INIT), the emulator and its namespace gone."""
        self._stack.close()
