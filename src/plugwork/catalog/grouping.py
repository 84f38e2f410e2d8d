"""χ -> module tree: look every slave up, fold multi-ESC modules, map ESC ports to connectors."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import CatalogError, ModelError
from ..topology import NetworkTree
from .library import Catalog
from .schema import Identifier, ModuleDescription


@dataclass(frozen=True)
class ModuleNode:
    """One module on the bus: its description, unit serial, slaves, and where it is mounted."""

    index: int  # place in ring order of the module's first ESC
    description: ModuleDescription
    slaves: tuple[int, ...]  # slave position of ESC k at index k
    serial: int
    parent: int | None  # module index; None for the base
    connector: str | None  # connector of the parent it hangs on
    omega: float  # mount rotation about the connector Z (rad)


@dataclass(frozen=True)
class ModuleTree:
    """The modules of a robot, parents before children."""

    modules: tuple[ModuleNode, ...]

    def children(self, index: int) -> list[ModuleNode]:
        """Indices of the modules mounted on module `index`."""
        return [m for m in self.modules if m.parent == index]


def _ident(code: int) -> str:
    try:
        return str(Identifier.from_product_code(code))
    except ValueError:
        return f"product code 0x{code:08X}"


def group_modules(tree: NetworkTree, catalog: Catalog, mounts: dict[int, float] | None = None) -> ModuleTree:
    """Fold ESCs into modules; `mounts` gives Ω by unit serial (the bus cannot see it)."""
    mounts = mounts or {}
    owner: dict[int, tuple[int, int]] = {}  # slave position -> (module index, ESC index)
    building: list[dict] = []
    for node in tree.nodes:
        s = node.slave
        pos = node.position
        if node.parent == 0:
            desc = _lookup(catalog, s, pos)
            if not desc.is_base:
                raise ModelError(f"slave {pos}: the first slave is a {desc.name} ({desc.identifier.type}); a base must face the master")
            _check_ports(desc, 0, s.ports_implemented, pos)
            owner[pos] = (0, 0)
            building.append(dict(desc=desc, slaves=[pos], serial=s.serial, parent=None, connector=None))
            continue
        mi, k = owner[node.parent]
        parent = building[mi]
        pdesc: ModuleDescription = parent["desc"]
        target = pdesc.escs[k].ports.get(node.parent_port)
        where = f"slave {pos} (on port {node.parent_port} of slave {node.parent}, a {pdesc.name})"
        if target is None:
            raise ModelError(f"{where}: that port serves no connector of {pdesc.name}")
        if target.startswith("esc") and target[3:].isdigit():
            j = int(target[3:])
            if s.product_code != pdesc.bus_identity[1] or s.serial != parent["serial"]:
                raise ModelError(
                    f"{where}: expected ESC {j} of the same {pdesc.name} (serial {parent['serial']}), "
                    f"found {_ident(s.product_code)} serial {s.serial}"
                )
            _check_ports(pdesc, j, s.ports_implemented, pos)
            owner[pos] = (mi, j)
            parent["slaves"].append(pos)
            continue
        desc = _lookup(catalog, s, pos)
        if desc.is_base:
            raise ModelError(f"{where}: a base ({desc.name}) cannot hang on another module")
        theirs, mine = pdesc.connector(target), desc.input
        if not theirs.mates_with(mine):
            raise ModelError(
                f"{where}: {desc.name} input ({mine.gender} {mine.type} {mine.size}) does not mate with "
                f"connector {target} ({theirs.gender} {theirs.type} {theirs.size})"
            )
        _check_ports(desc, 0, s.ports_implemented, pos)
        owner[pos] = (len(building), 0)
        building.append(dict(desc=desc, slaves=[pos], serial=s.serial, parent=mi, connector=target))
    holder: dict[int, dict] = {}
    for b in building:
        other = holder.setdefault(b["serial"], b)
        if other is not b:
            raise ModelError(
                f"slaves {other['slaves'][0]} and {b['slaves'][0]}: two modules ({other['desc'].name}, {b['desc'].name}) "
                f"report the same unit serial {b['serial']}; a serial identifies one physical unit"
            )
    modules = []
    for i, b in enumerate(building):
        desc = b["desc"]
        if len(b["slaves"]) != len(desc.escs):
            raise ModelError(
                f"slave {b['slaves'][0]}: {desc.name} has {len(desc.escs)} ESCs but only {len(b['slaves'])} answered"
            )
        modules.append(
            ModuleNode(i, desc, tuple(b["slaves"]), b["serial"], b["parent"], b["connector"], mounts.get(b["serial"], 0.0))
        )
    return ModuleTree(modules=tuple(modules))


def _lookup(catalog: Catalog, s, pos: int) -> ModuleDescription:
    desc = catalog.lookup_slave(s.vendor_id, s.product_code, s.revision, where=f"slave {pos}")
    vendor = desc.bus_identity[0]
    if vendor != s.vendor_id:
        raise CatalogError(f"slave {pos}: vendor id 0x{s.vendor_id:08X} does not match {desc.name}'s 0x{vendor:08X}")
    return desc


def _check_ports(desc: ModuleDescription, esc: int, implemented: tuple[int, ...], pos: int) -> None:
    expected = desc.escs[esc].implemented
    if tuple(implemented) != tuple(expected):
        raise ModelError(
            f"slave {pos}: port descriptor says ports {list(implemented)} are implemented, "
            f"but ESC {esc} of {desc.name} has {list(expected)}"
        )
