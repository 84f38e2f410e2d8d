"""The rig desk: the simulated rig a person changes by hand (modules plugged, inserted,
unplugged, the whole rig rebuilt as a design proposal) and a hand on a tip. A robot on a
real bus has no rig: every request here is then refused (404)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..assembly import Assembly, parse_assembly
from ..bus.slave.virtual import mounts_of
from .modes import Refused
from .tips import chain_tip

if TYPE_CHECKING:
    from ..sim.rig import VirtualRig
    from .host import Door

MAX_HAND_FORCE = 100.0  # N


def fresh_units(chosen: Assembly, like: Assembly) -> Assembly:
    """A proposal as the rig is to become it: its base keeps the rig's base serial (the
    same base stays bolted down), every other module is a fresh unit."""
    fresh = max(like.serial_of(i) for i in range(len(like.modules))) + 1
    modules = []
    for i, m in enumerate(chosen.modules):
        same_base = i == 0 and m.module == like.modules[0].module
        modules.append({**m.model_dump(), "serial": like.serial_of(0) if same_base else fresh + i})
    return parse_assembly({"name": chosen.name, "summary": chosen.summary, "modules": modules}, chosen.name)


class RigDesk:
    """The simulated rig (`sim`, None on a real bus) and the hand on its tips."""

    def __init__(self, door: "Door", sim: "VirtualRig | None") -> None:
        self.door, self.sim = door, sim

    def _rig(self, what: str = "this robot is on a real bus") -> "VirtualRig":
        if self.sim is None:
            raise Refused(f"there is no simulated rig: {what}", 404)
        return self.sim

    def change(self, kind: str, label: str, module=None, parent=None, connector=None, omega_deg=0.0) -> dict:
        """Plug, insert or unplug a module."""
        if kind not in ("plug", "insert", "unplug"):
            self._rig()
            raise Refused(f"no rig change {kind!r}: plug, insert or unplug", 404)
        apply = self._rig().prepare(kind, label, module, parent, connector, omega_deg)  # the costly part, here

        def fn(rt):
            apply()
            what = {"plug": f"{module} plugged on {parent}.{connector} as '{label}'",
                    "insert": f"{module} inserted on {parent}.{connector} as '{label}', before what hung there",
                    "unplug": f"'{label}' and everything below it unplugged"}[kind]
            self.door.event("rig", f"rig: {what}; the bus watcher will see it", change=kind, label=label, module=module,
                            parent=parent, connector=connector)
            return {"ok": True}
        return self.door.call(fn)

    def build(self, chosen: Assembly, job_id: str, rank: int) -> dict:
        """Become design proposal `chosen` (`rank` of search `job_id`): the runtime rediscovers
        it like any change, and is told the proposal's mount rotations, which no bus shows."""
        rig = self._rig("build the proposal by hand from its assembly file")
        assembly = fresh_units(chosen, rig.assembly)
        apply = rig.prepare_assembly(assembly)
        mounts = mounts_of(assembly)  # the proposal's Ω, told as a site file would

        def fn(rt):
            rt.mounts = {**rt.mounts, **mounts}
            apply()
            self.door.event("rig", f"rig: rebuilt as design proposal {rank} ({len(assembly.modules)} modules); the bus "
                            "watcher will see it", change="design", label=assembly.name, design=job_id, rank=rank)
            return {"ok": True, "assembly": assembly.name, "modules": len(assembly.modules)}
        return self.door.call(fn)

    def push(self, frame: str | None, force=None, target=None) -> dict:
        """A hand on the tip: a constant force, or a hand that guides it to a target (a hand
        already there takes the new target, as a drag does; the target stays above the table).
        Answers the target the hand goes to."""
        rig = self._rig()
        if (force is None) == (target is None):
            raise Refused("give either force or target", 422)
        f = None if force is None else np.asarray(force, float)
        if f is not None and np.linalg.norm(f) > MAX_HAND_FORCE:
            raise Refused(f"force: at most {MAX_HAND_FORCE:g} N", 422)
        frame = chain_tip(self.door.rt.robot, frame)

        def fn(rt):
            if target is not None:
                goal = rig.hand(np.asarray(target, float), site=frame)
                return {"ok": True, "target": goal.tolist()}
            rig.push(frame, None if not f.any() else f)
            return {"ok": True, "target": None}
        return self.door.call(fn)

    def let_go(self, frame: str | None = None) -> dict:
        """The hand lets go of the tip (the robot stays where it was: gravity compensation)."""
        rig = self._rig()
        frame = chain_tip(self.door.rt.robot, frame)

        def fn(rt):
            rig.hand(None, site=frame)
            return {"ok": True, "target": None}
        return self.door.call(fn)

    def layout(self) -> dict:
        """The rig as the person sees it: its modules (by their labels) and the free
        connectors where a module can be plugged now (for the build panel)."""
        if self.sim is None:
            return {"modules": [], "free_connectors": []}
        asm = self.sim.assembly
        used = {(m.parent, m.connector) for m in asm.modules if m.parent}
        free = []
        for m in asm.modules:
            for c in self.sim.catalog.by_name(m.module).outputs:
                if (m.name, c.name) not in used:
                    free.append({"parent": m.name, "connector": c.name, "module": m.module})
        modules = [{"label": m.name, "module": m.module, "parent": m.parent, "connector": m.connector,
                    "serial": asm.serial_of(i)} for i, m in enumerate(asm.modules)]
        return {"modules": modules, "free_connectors": free}
