"""Bus stage: ESC model, the virtual ring, and the bus snapshot every other stage starts from."""

from .assembly import Assembly, Mounted, load_assembly, parse_assembly
from .snapshot import BusSnapshot, SlaveRecord, load_snapshot, parse_snapshot
from .virtual import VirtualBus, build_virtual_bus, mounts_of

__all__ = [
    "Assembly", "BusSnapshot", "Mounted", "SlaveRecord", "VirtualBus",
    "build_virtual_bus", "load_assembly", "load_snapshot", "mounts_of", "parse_assembly", "parse_snapshot",
]
