"""Bus specs as the command line writes them: ``virtual:ASSEMBLY.yaml`` or ``soem:IFNAME``."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..catalog.library import Catalog
from ..errors import PlugworkError
from ..assembly import Assembly, load_assembly
from .snapshot import BusSnapshot
from .slave.virtual import build_virtual_bus, mounts_of


@dataclass(frozen=True)
class BusReading:
    """What a bus gave: its snapshot, and the mount rotations Ω where the source knows them
    (an assembly file does; a real bus cannot tell)."""

    snapshot: BusSnapshot
    mounts: dict[int, float] = field(default_factory=dict)  # Ω by serial, where the source knows it
    label: str = ""


def read_assembly(assembly: Assembly, catalog: Catalog) -> BusReading:
    """The reading of an assembly's virtual ring (a frame walk through its ESC models)."""
    bus = build_virtual_bus(assembly, catalog)
    return BusReading(bus.snapshot(), mounts_of(assembly), assembly.name)


def read_bus(spec: str, catalog: Catalog, *, scan_timeout: float = 10.0) -> BusReading:
    """Read `virtual:ASSEMBLY.yaml` or `soem:IFNAME` (a scan until two readings agree)."""
    kind, _, target = spec.partition(":")
    if kind == "virtual" and target:
        return read_assembly(load_assembly(target), catalog)
    if kind == "soem" and target:
        from .master.soem import read_soem

        return BusReading(read_soem(target, scan_timeout=scan_timeout), {}, target)
    raise PlugworkError(f"bus {spec!r}: expected virtual:ASSEMBLY.yaml or soem:IFNAME")
