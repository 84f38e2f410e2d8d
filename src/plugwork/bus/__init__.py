"""Bus stage: the bus snapshot every other stage starts from (`snapshot`), and the rooms that
make one: `standard` (what both sides read from the standards), `slave` (the ESC model and
the emulated devices, the virtual ring), `wire` (frames and the emulator that answers them),
`master` (discovery, the poll, SOEM, the service tools, drives and clocks as a master runs
them). `backends` reads the bus specs of the command line."""

from .snapshot import BusSnapshot, SlaveRecord, load_snapshot, parse_snapshot
from .slave.virtual import VirtualBus, build_virtual_bus, mounts_of

__all__ = [
    "BusSnapshot", "SlaveRecord", "VirtualBus", "build_virtual_bus", "load_snapshot", "mounts_of", "parse_snapshot",
]
