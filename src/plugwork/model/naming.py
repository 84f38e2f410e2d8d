"""Names that survive reconfiguration.

A chain is named after the base connector it starts from (A, B, ... in the base's
declared order) plus, at each branching module (two or more outputs), the 1-based index
of the connector it leaves through: ``A``, ``B``, ``A1``, ``A2``. Inserting a module
with a single output changes no chain name, so ``ee_A`` and ``chain_A`` stay put.
Module names (``A_m3``) carry the depth and may shift; nothing semantic refers to them.
"""

from __future__ import annotations

from dataclasses import dataclass
from string import ascii_uppercase

from ..catalog import ModuleTree


@dataclass(frozen=True)
class ModuleNames:
    """Each module's chain prefix and name (A_m2), by index."""

    prefix: tuple[str, ...]  # chain prefix of each module ("" for the base)
    module: tuple[str, ...]  # unique module name of each module


def name_modules(tree: ModuleTree) -> ModuleNames:
    """Names by chain and depth: they survive an insertion elsewhere, and a hub adds suffixes (A2, A3)."""
    prefix: list[str] = []
    depth: list[int] = []
    names: list[str] = []
    for m in tree.modules:
        if m.parent is None:
            prefix.append("")
            depth.append(0)
            names.append("base")
            continue
        parent = tree.modules[m.parent]
        outputs = [c.name for c in parent.description.outputs]
        k = outputs.index(m.connector)
        if parent.parent is None:
            p = ascii_uppercase[k] if k < 26 else f"Z{k}"
        elif len(outputs) > 1:
            p = f"{prefix[m.parent]}{k + 1}"
        else:
            p = prefix[m.parent]
        prefix.append(p)
        depth.append(depth[m.parent] + 1)
        names.append(f"{p}_m{depth[-1]}")
    return ModuleNames(prefix=tuple(prefix), module=tuple(names))
