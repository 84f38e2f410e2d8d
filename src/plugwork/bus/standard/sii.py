"""A slave's SII EEPROM read as ETG.2010 lays it out: the categories after word 0x40, and the
process data objects its TxPDO/RxPDO categories describe (what a master maps without CoE)."""

from __future__ import annotations

import struct
from dataclasses import asdict, dataclass
from typing import Callable

from . import registers as R
from .objects import DATA_TYPES

#: the most words a category walk reads (a corrupt length must not run away)
MAX_WORDS = 0x4000


@dataclass(frozen=True)
class PdoEntry:
    """One mapped object: index, subindex, bit length and data type."""

    index: int
    sub: int
    bits: int
    type: str


@dataclass(frozen=True)
class Pdo:
    """A process data object: outputs (RxPDO, master to slave) or inputs (TxPDO), its sync manager."""

    direction: str
    index: int
    sm: int
    entries: tuple[PdoEntry, ...]

    def json(self) -> dict:
        """As `plugwork pdos --json` prints it."""
        return asdict(self)


def categories(word: Callable[[int], int]) -> dict[int, bytes]:
    """Every category's data, by type (`word(address)` reads one 16-bit SII word)."""
    out: dict[int, bytes] = {}
    address = R.SII_FIRST_CATEGORY
    while address < MAX_WORDS:
        kind = word(address)
        if kind in (R.CAT_END, 0x0000):
            return out
        length = word(address + 1)
        data = b"".join(struct.pack("<H", word(address + 2 + k)) for k in range(length))
        out.setdefault(kind, data)
        address += 2 + length
    raise ValueError(f"SII: no end marker within {MAX_WORDS} words")


def pdos(word: Callable[[int], int]) -> list[Pdo]:
    """The PDOs of a slave's TxPDO and RxPDO categories, entry by entry."""
    found = categories(word)
    out = []
    for kind, direction in ((R.CAT_RXPDO, "outputs"), (R.CAT_TXPDO, "inputs")):
        data, at = found.get(kind, b""), 0
        while at + 8 <= len(data):
            index, n, sm, _, _, _ = struct.unpack_from("<HBBBBH", data, at)
            at += 8
            entries = []
            for _ in range(n):
                obj, sub, _, dtype, bits, _ = struct.unpack_from("<HBBBBH", data, at)
                at += 8
                entries.append(PdoEntry(obj, sub, bits, DATA_TYPES.get(dtype, (f"0x{dtype:02X}",))[0]))
            out.append(Pdo(direction, index, sm, tuple(entries)))
    return out
