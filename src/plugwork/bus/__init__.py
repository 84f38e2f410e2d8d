"""Bus stage: ESC model, the virtual ring, and the bus snapshot every other stage starts from."""

from .snapshot import BusSnapshot, SlaveRecord, load_snapshot, parse_snapshot
from .virtual import VirtualBus, build_virtual_bus, mounts_of

__all__ = [
    "BusSnapshot", "SlaveRecord", "VirtualBus", "build_virtual_bus", "load_snapshot", "mounts_of", "parse_snapshot",
]
