"""One runtime of the shared-store tests, in a process of its own: the 4-DOF pen arm with
its own unit serials (`--base`), its wrist unit `--wrist`, its history in the store at
`--store`; it can keep a (made-up) identification of its wrist first. Prints one JSON line."""

from __future__ import annotations

import argparse
import json

from plugwork.catalog import load_catalog
from plugwork.catalog.schema import Inertia
from plugwork.catalog.units import BodyEstimate, UnitParameters
from plugwork.control import PAPER_STACK
from plugwork.examples import load_example
from plugwork.runtime import ControllerPlugin, HistoryPlugin, Runtime
from plugwork.sim.rig import VirtualRig
from plugwork.store import ModuleStore

p = argparse.ArgumentParser()
p.add_argument("--store", required=True)
p.add_argument("--name", required=True)
p.add_argument("--base", type=int, required=True)
p.add_argument("--wrist", type=int, required=True)
p.add_argument("--seconds", type=float, default=3.0)
p.add_argument("--identify", action="store_true")
args = p.parse_args()

arm = load_example("arm4_pen")
modules = tuple(m.model_copy(update={"serial": args.wrist if m.name == "wrist" else args.base + k})
                for k, m in enumerate(arm.modules))
catalog = load_catalog()
rig = VirtualRig(arm.model_copy(update={"modules": modules}), catalog)
store = ModuleStore(args.store, timeout=10.0)
if args.identify:  # the wrist's bodies 10 % heavier than the catalog says
    est = tuple(BodyEstimate(part=b.part, mass=b.mass * 1.1, com=tuple(b.com), std=(0.0,) * 10,
                             inertia=Inertia(ixx=b.inertia[0, 0], iyy=b.inertia[1, 1], izz=b.inertia[2, 2],
                                             ixy=b.inertia[0, 1], ixz=b.inertia[0, 2], iyz=b.inertia[1, 2]))
                for b in rig.robot.bodies.bodies if b.serial == args.wrist)
    code = next(m.description.identifier.product_code for m in rig.robot.modules.modules if m.serial == args.wrist)
    store.identified(f"{args.name} v001", "full", [UnitParameters(serial=args.wrist, product_code=code, bodies=est)], {})
history = HistoryPlugin(store)
history.FLUSH_S = 0.02  # a write every 20 cycles: two runtimes write at once, all the time
rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK), history], store=store, name=args.name).start()
rt.run(args.seconds)
rt.stop()
wrist_mass = sum(b.mass for b in rt.robot.bodies.bodies if b.serial == args.wrist)
print(json.dumps({"identified": list(rt.robot.identified), "cycles": rt.stats.cycles, "wrist_mass": wrist_mass,
                  "holding": rt.holding}))
