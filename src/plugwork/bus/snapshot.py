"""The bus snapshot: what a master reads of every slave, in ring order.

It is the single input of everything downstream, so that a snapshot saved as JSON
reproduces the same model byte for byte.
"""

from __future__ import annotations

import json
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..documents import field_path, read_document, validate
from ..errors import SnapshotError
from ..limits import MAX_SLAVES
from .standard.registers import implemented_ports, open_ports

U32 = Field(ge=0, le=0xFFFFFFFF)

#: a slave with no unit serial at all (0 in its SII and in 0x1018:04) runs under one made of
#: this and its ring position: the robot works, the module store keeps nothing of it
ANONYMOUS_SERIAL = 0xFFFF0000


def unit_serial(serial: int, position: int) -> int:
    """The serial a unit runs under: its own, or an anonymous one by ring position."""
    return serial or ANONYMOUS_SERIAL | position


def is_anonymous(serial: int) -> bool:
    """Whether a serial is one of a unit without identity (not kept by the module store)."""
    return serial & 0xFFFF0000 == ANONYMOUS_SERIAL


class SlaveRecord(BaseModel):
    """One slave as the bus showed it: identity (SII), DL status and port descriptor."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    position: int = Field(ge=1, description="1-based place on the ring")
    dl_status: int | None = Field(None, ge=0, le=0xFFFF, description="register 0x0110")
    open_ports: tuple[int, ...] | None = Field(None, description="instead of dl_status: ports with a partner")
    port_descriptor: int = Field(ge=0, le=0xFF, description="register 0x0007")
    vendor_id: int = U32
    product_code: int = U32
    revision: int = U32
    serial: int = U32

    @model_validator(mode="after")
    def _one_port_source(self) -> "SlaveRecord":
        if (self.dl_status is None) == (self.open_ports is None):
            raise ValueError("give exactly one of dl_status and open_ports")
        if self.open_ports is not None:
            if any(p not in (0, 1, 2, 3) for p in self.open_ports) or len(set(self.open_ports)) != len(self.open_ports):
                raise ValueError(f"open_ports must be distinct ports 0..3, got {list(self.open_ports)}")
        return self

    @property
    def ports_open(self) -> tuple[int, ...]:
        """Ports whose link is up (DL status), lowest first."""
        if self.open_ports is not None:
            return tuple(sorted(self.open_ports))
        return open_ports(self.dl_status)

    @property
    def ports_implemented(self) -> tuple[int, ...]:
        """Ports the ESC has (port descriptor)."""
        return implemented_ports(self.port_descriptor)


class BusSnapshot(BaseModel):
    """Every slave in ring order: what topology reconstruction starts from."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    slaves: tuple[SlaveRecord, ...] = Field(max_length=MAX_SLAVES)

    @model_validator(mode="after")
    def _positions(self) -> "BusSnapshot":
        first: dict[int, SlaveRecord] = {}
        for i, s in enumerate(self.slaves, start=1):
            if s.position != i:
                raise ValueError(f"slave {i}: its position field says {s.position}; positions run 1..N in ring order")
            other = first.setdefault(s.serial, s)
            if other is not s and (other.vendor_id, other.product_code, other.revision) != (s.vendor_id, s.product_code, s.revision):
                raise ValueError(
                    f"slaves {other.position} and {i} have the same unit serial {s.serial} but different identities "
                    f"(product codes 0x{other.product_code:08X} and 0x{s.product_code:08X}); a serial identifies one unit"
                )
        return self

    def to_json(self) -> str:
        """The snapshot file's text (the format is in the README)."""
        return json.dumps(self.model_dump(mode="json", exclude_none=True), indent=2) + "\n"


def _where(loc: tuple) -> str:
    if len(loc) >= 2 and loc[0] == "slaves" and isinstance(loc[1], int):
        rest = f", field {field_path(loc[2:])}" if len(loc) > 2 else ""
        return f"slave at index {loc[1]} (position {loc[1] + 1}){rest}"
    return field_path(loc)


def parse_snapshot(data: object, source: str = "snapshot") -> BusSnapshot:
    """A snapshot from parsed JSON; errors name the slave position and the field."""
    return validate(BusSnapshot, data, source, SnapshotError, where=_where)


def load_snapshot(path: Path | str) -> BusSnapshot:
    """A snapshot file; errors name the file, the slave position and the field."""
    return parse_snapshot(read_document(path, SnapshotError), str(path))
