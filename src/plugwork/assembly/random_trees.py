"""Random assemblies over a catalog: for property tests and for benchmarks of large trees."""

from __future__ import annotations

import random

from ..catalog.library import Catalog
from ..errors import PlugworkError
from . import Assembly, Mounted
from ..bus.slave.virtual import build_virtual_bus


def random_assembly(catalog: Catalog, n_slaves: int, rng: random.Random, *, name: str = "random") -> Assembly:
    """A base, then modules plugged on random free compatible connectors until about
    `n_slaves` ESCs answer (never more); every module type may appear, bases only at the root."""
    descs = sorted((d for d in catalog.by_code.values() if d.variant_of is None), key=lambda d: d.name)
    bases = [d for d in descs if d.is_base]
    others = [d for d in descs if not d.is_base]
    base = rng.choice(bases)
    modules = [Mounted(name="u0", module=base.name)]
    free = [("u0", base, c) for c in base.outputs]
    count = len(base.escs)
    while free and count < n_slaves:
        label, parent, conn = free.pop(rng.randrange(len(free)))
        fits = [d for d in others if conn.mates_with(d.input) and count + len(d.escs) <= n_slaves]
        if not free:  # keep the tree growing: the last free connector takes a module with outputs
            fits = [d for d in fits if d.outputs] or fits
        if not fits:
            continue
        desc = rng.choice(fits)
        mine = f"u{len(modules)}"
        modules.append(Mounted(name=mine, module=desc.name, parent=label, connector=conn.name))
        free.extend((mine, desc, c) for c in desc.outputs)
        count += len(desc.escs)
    return Assembly(name=name, modules=tuple(modules))


def random_assembly_of_size(catalog: Catalog, n_slaves: int, *, seeds: int = 2000) -> Assembly:
    """The first seeded random assembly with exactly `n_slaves` ESCs (for benchmarks)."""
    for seed in range(seeds):
        asm = random_assembly(catalog, n_slaves, random.Random(seed), name=f"tree{n_slaves}")
        if len(build_virtual_bus(asm, catalog).ring()) == n_slaves:
            return asm
    raise PlugworkError(f"no random tree of exactly {n_slaves} slaves in {seeds} seeds")
