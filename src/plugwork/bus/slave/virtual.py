"""The embedded virtual bus: ESC models wired as an assembly file says, read like a master would."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ...assembly import Assembly
from ...catalog.library import Catalog
from ...catalog.schema import ModuleDescription
from ...errors import AssemblyError
from ..snapshot import BusSnapshot, SlaveRecord, unit_serial
from ..standard import registers as R
from ..standard.cia402 import Scaling
from ..standard.layout import tool_entries
from ..standard.objects import IDENTITY, IDENTITY_SERIAL
from .cia402_device import Cia402Device
from .esc import Esc, SiiIdentity


@dataclass
class VirtualBus:
    """A tree of ESCs hanging below the master on the first ESC's port 0."""

    root: Esc
    units: dict[str, list[Esc]] = field(default_factory=dict)

    def ring(self) -> list[Esc]:
        """Slaves in the order a frame meets their processing units (a real frame walk)."""
        order: list[Esc] = []
        esc, entry = self.root, 0
        while True:
            if entry == 0:
                order.append(esc)
            out = esc.exit_port(entry)
            if out:
                esc, entry = esc.links[out], 0
            elif esc.upstream is None:
                return order
            else:
                esc, entry = esc.upstream

    def snapshot(self) -> BusSnapshot:
        """Read the ring as a master would: a frame walk through the ESC models."""
        slaves = []
        for position, esc in enumerate(self.ring(), start=1):
            esc.write(R.STATION_ADDRESS, (0x1000 + position).to_bytes(2, "little"))
            serial = esc.read_sii_u32(R.SII_SERIAL)
            if serial == 0 and esc.objects is not None:  # as a master reads it then: the identity object
                serial = esc.objects.value(IDENTITY, IDENTITY_SERIAL)
            serial = unit_serial(serial, position)
            slaves.append(
                SlaveRecord(
                    position=position,
                    dl_status=esc.read_u16(R.DL_STATUS),
                    port_descriptor=esc.read(R.PORT_DESCRIPTOR, 1)[0],
                    vendor_id=esc.read_sii_u32(R.SII_VENDOR_ID),
                    product_code=esc.read_sii_u32(R.SII_PRODUCT_CODE),
                    revision=esc.read_sii_u32(R.SII_REVISION),
                    serial=serial,
                )
            )
        return BusSnapshot(slaves=tuple(slaves))


def _escs_of(desc: ModuleDescription, label: str, serial: int) -> list[Esc]:
    escs = []
    vendor_id, product_code, revision = desc.bus_identity
    for k, spec in enumerate(desc.escs):
        identity = SiiIdentity(
            vendor_id=vendor_id,
            product_code=product_code,
            revision=revision,
            serial=serial,
            serial_in_sii=desc.match is None,  # a commercial drive's SII says 0; its 0x1018:04 has it
            name=desc.name if k == 0 else f"{desc.name}/esc{k}",
            process_data=k == 0 and (desc.joint is not None or desc.actuation is not None),
            mailbox=spec.mailbox == "coe",
        )
        tool = tool_entries(desc.actuation) if k == 0 and desc.actuation is not None else None
        escs.append(Esc(spec.implemented, identity, label=f"{label}/esc{k}", drive=cia402_device(desc) if k == 0 else None,
                        tool=tool))
    for k, spec in enumerate(desc.escs):
        for port, target in spec.ports.items():
            if target.startswith("esc") and target[3:].isdigit():
                escs[k].plug(port, escs[int(target[3:])])
    return escs


def cia402_device(desc: ModuleDescription) -> Cia402Device | None:
    """The CiA 402 drive a joint module's description says it carries (None for plugwork's own)."""
    joint = desc.joint
    if joint is None or joint.drive.cia402 is None:
        return None
    return Cia402Device(Scaling.of_joint(joint))


def port_of(desc: ModuleDescription, connector: str) -> tuple[int, int]:
    """(ESC index, port) that serves a connector."""
    for k, spec in enumerate(desc.escs):
        for port, target in spec.ports.items():
            if target == connector:
                return k, port
    raise KeyError(connector)


def build_virtual_bus(assembly: Assembly, catalog: Catalog) -> VirtualBus:
    """The ESC models of an assembly, wired as its connectors say."""
    descs: dict[str, ModuleDescription] = {}
    units: dict[str, list[Esc]] = {}
    for i, m in enumerate(assembly.modules):
        where = f"{assembly.name}: modules.{i} ({m.name})"
        desc = catalog.by_name(m.module, where=where)
        if m.parent is None:
            if not desc.is_base:
                raise AssemblyError(f"{where}: the first module must be a base, {m.module} is a {desc.identifier.type}")
        else:
            if desc.is_base:
                raise AssemblyError(f"{where}: a base cannot hang on another module")
            parent = descs[m.parent]
            names = [c.name for c in parent.outputs]
            if m.connector not in names:
                raise AssemblyError(f"{where}: {m.parent} ({parent.name}) has no output connector {m.connector!r}; it has {names}")
            theirs, mine = parent.connector(m.connector), desc.input
            if not theirs.mates_with(mine):
                raise AssemblyError(
                    f"{where}: its input ({mine.gender} {mine.type} {mine.size}) does not mate with "
                    f"{m.parent}.{m.connector} ({theirs.gender} {theirs.type} {theirs.size})"
                )
        units[m.name] = _escs_of(desc, m.name, assembly.serial_of(i))
        descs[m.name] = desc
        if m.parent is not None:
            k, port = port_of(descs[m.parent], m.connector)
            units[m.parent][k].plug(port, units[m.name][0])
    return VirtualBus(root=units[assembly.modules[0].name][0], units=units)


def mounts_of(assembly: Assembly) -> dict[int, float]:
    """Mount rotations Ω (rad) by unit serial: what a site file tells discovery, the bus cannot."""
    return {
        assembly.serial_of(i): math.radians(m.omega_deg) for i, m in enumerate(assembly.modules) if m.omega_deg
    }
