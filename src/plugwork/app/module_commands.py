"""`plugwork identify` and `plugwork modules`: each unit learns its own model, and keeps a
history, in the module store (by serial)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ..errors import PlugworkError
from ..examples import example_names, load_example
from .options import add_record_option, bounded, count, plant_config

MAX_EXCITATION_S = 600.0


def store_location(args):
    """What `--store` names (a file, or a postgresql:// URL), else the default store."""
    from ..store import default_store

    return args.store if getattr(args, "store", None) else default_store()


def store_of(args):
    """The module store `--store` names, else the default one."""
    from ..store import ModuleStore

    return ModuleStore(store_location(args))


def units_of(store) -> dict:
    """Identified parameters for a model; a store that cannot be read is said once, and the
    catalog's values are used (a model is never refused for its store)."""
    from ..errors import StoreError

    try:
        return store.parameters()
    except StoreError as e:
        print(f"plugwork: warning: using the catalog's parameters: {e}", file=sys.stderr)
        return {}


def store_option(p) -> None:
    """Add --store (the module store's file) to a command."""
    p.add_argument("--store", metavar="FILE|postgresql://…",
                   help="module store of identified parameters and history: an SQLite file, or a PostgreSQL "
                        "server a lab shares (default: $PLUGWORK_STORE, else ~/.local/share/plugwork/modules.sqlite)")


def _progress(enabled: bool):
    tty = enabled and sys.stderr.isatty()

    def phase(text: str) -> None:
        if enabled:
            print(f"[plugwork identify] {text}", file=sys.stderr, flush=True)

    def fraction(x: float) -> None:
        if tty:
            sys.stderr.write(f"\r  excitation {100 * x:5.1f} %" + ("\n" if x >= 1 else ""))
            sys.stderr.flush()

    return phase, fraction


def _rig(args, catalog):
    """The robot to identify: a simulated rig (with the stated plant error and payload) or a SOEM bus."""
    from ..assembly import load_assembly
    from ..bus.slave.virtual import mounts_of
    from ..sim import ModelErrorSpec
    from ..sim.perturb import Payload
    from ..sim.rig import VirtualRig

    kind, _, target = (args.bus or "").partition(":")
    if args.bus and kind == "soem" and target:
        if args.model_error or args.payload_kg:
            raise PlugworkError("--model-error and --payload-kg describe a simulated rig, not a real bus")
        from ..bus.master.soem import catalog_backend

        return catalog_backend(target, catalog, scan_timeout=args.scan_timeout), {}, True
    if args.bus and not (kind == "virtual" and target):
        raise PlugworkError(f"--bus {args.bus!r}: expected virtual:ASSEMBLY.yaml or soem:IFNAME")
    assembly = load_assembly(target) if args.bus else load_example(args.example)
    e = args.model_error
    error = ModelErrorSpec(mass=e, inertia=e, com=0.04 * e, friction=min(0.9, 4 * e), seed=args.seed)
    payload = Payload(mass=args.payload_kg) if args.payload_kg else None
    config = plant_config(args, model_error=error, payload=payload)
    return VirtualRig(assembly, catalog, config), mounts_of(assembly), False


def cmd_identify(args) -> int:
    """`plugwork identify`: excite the robot, identify its units, keep the results by serial."""
    from ..catalog import load_catalog
    from ..control import PAPER_STACK
    from ..control.controller import warm_up
    from ..documents import ensure_folder, write_all
    from ..identify import ExcitePlugin, identify_running
    from ..record import recording
    from ..runtime import ControllerPlugin, HistoryPlugin, Runtime
    from ..runtime.priority import realtime as realtime_priority

    phase, fraction = _progress(not args.json)
    catalog = load_catalog(args.catalog or ())
    out = Path(args.out)
    ensure_folder(out)
    store = store_of(args)
    store.check_writable()  # refused before anything moves
    backend, mounts, realtime = _rig(args, catalog)
    control = ControllerPlugin(PAPER_STACK)
    excite = ExcitePlugin(control)
    warm_up()
    record = recording(args.record)
    rt = Runtime(backend, catalog, [control, excite, HistoryPlugin(store), *filter(None, [record])], mounts=mounts,
                 realtime=realtime, store=store, name="plugwork")
    try:
        # a real bus: the loop paced to the wall clock at real-time priority, as `run --realtime`
        with realtime_priority(realtime):
            rt.start()
            used = len(rt.robot.identified)
            phase(f"{rt.robot.dof}-DOF robot, {len(rt.robot.modules.modules)} units"
                  + (f" ({used} with identified parameters already: the prior)" if used else ""))
            what = "the payload" if args.payload else "every unit's friction and inertias"
            phase(f"exciting for {args.duration:g} s about the home pose to identify {what}")
            if not realtime:  # on a bus no torque goes out (and the drives' watchdog stays off) before
                rt.run(0.2)  # the first excitation is designed: a design beside a running loop can stall it
            result = identify_running(rt, excite, args.duration, payload=args.payload, seed=args.seed,
                                      progress=fraction, note=phase)
        label = rt.reconfigurations[-1].folder.name if rt.reconfigurations[-1].folder else f"plugwork v{rt.version:03d}"
        store.identified(label, "payload" if args.payload else "full", result.units.values(), result.summary())
    finally:
        rt.stop()
        if hasattr(backend, "close"):
            backend.close()
    joints = tuple(j.name for j in rt.robot.joints)
    report = {"robot": rt.robot.name, "dof": rt.robot.dof, "joints": list(joints), "kind": "payload" if args.payload else "full",
              "excitation_s": args.duration, "store": store.location,
              # the simulated world (a real bus has its own)
              "plant": None if realtime else {"profile": args.plant[0], "overrides": args.plant[1]},
              **result.report(), "recording": record.summary.to_json() if record is not None else None}
    write_all(out, {"identification.json": json.dumps(report, indent=2) + "\n"})
    _plot_fit(result, joints, out / "fit.png")
    if args.json:
        print(json.dumps(report))
        return 0
    print(result.table(joints))
    print(f"stored {len(result.units)} units by serial in {store.location}; wrote {out / 'identification.json'}, {out / 'fit.png'}")
    if record is not None:
        print(record.summary.said())
    return 0


def _plot_fit(result, joints: tuple[str, ...], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(len(joints))
    fig, ax = plt.subplots(figsize=(1.2 * len(joints) + 2.5, 4.2))
    ax.bar(x - 0.2, result.rms_before, 0.4, label="model before (catalog or earlier identification)", color="tab:orange")
    ax.bar(x + 0.2, result.rms_after, 0.4, label="identified", color="tab:blue")
    ax.set_xticks(x, joints, rotation=20, fontsize=8)
    ax.set_ylabel("residual torque RMS [N m]")
    ax.set_yscale("log")
    ax.set_title(f"held-out data: {result.rank} parameter directions determined, condition number {result.condition:.0f}",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cmd_modules(args) -> int:
    """`plugwork modules`: the units the store knows."""
    store = store_of(args)
    if args.forget is not None:
        n = store.forget(args.forget)
        print(f"serial {args.forget}: {n} identification(s) forgotten; its models use the catalog again")
        return 0
    if args.serial is not None:
        h = store.unit(args.serial)
        params = store.parameters().get(args.serial)
        data = {**h.to_json(), "parameters": params.model_dump() if params else None}
        if args.json:
            print(json.dumps(data))
            return 0
        print(f"serial {h.serial}: {h.module} (product code 0x{h.product_code:08X})")
        print(f"  seen {data['first_seen']} .. {data['last_seen']}, {h.operation_s / 3600:.2f} h in operation, "
              f"peak torque {100 * h.peak_torque_ratio:.0f} % of its limit")
        print(f"  robots: {', '.join(h.robots) or 'none'}")
        print(f"  faults: {len(h.faults)}" + "".join(f"\n    {f['time']}  {f['what']}" for f in data["faults"][-10:]))
        print(f"  identifications: {len(h.identifications)}"
              + "".join(f"\n    {i['time']}  {i['kind']} on {i['robot']}" for i in h.identifications))
        if params is not None:
            for b in params.bodies:
                print(f"    body {b.part}: mass {b.mass:.4f} kg, CoM {np.round(b.com, 4).tolist()} m")
            if params.friction:
                f = params.friction
                print(f"    friction: viscous {f.viscous:.3f} ± {f.viscous_std:.3f} N m s/rad, "
                      f"Coulomb {f.coulomb:.3f} ± {f.coulomb_std:.3f} N m")
            if params.payload:
                print(f"    payload: {params.payload.mass:.3f} ± {params.payload.mass_std:.3f} kg")
        return 0
    units = store.units()
    params = store.parameters()
    rows = [{**h.to_json(), "identified": h.serial in params} for h in units]
    if args.json:
        print(json.dumps({"store": store.location, "units": rows}))
        return 0
    head = f"{'serial':>8}  {'module':<18}{'last seen':<22}{'hours':>7}{'peak %':>8}{'robots':>7}{'faults':>7}  identified"
    print(head)
    print("-" * len(head))
    for h, r in zip(units, rows):
        print(f"{h.serial:>8}  {h.module:<18}{r['last_seen']:<22}{h.operation_s / 3600:>7.2f}{100 * h.peak_torque_ratio:>8.0f}"
              f"{len(h.robots):>7}{len(h.faults):>7}  {'yes' if r['identified'] else 'no'}")
    return 0


def add_parsers(sub, scan_timeout, plant) -> None:
    """The identify and modules commands."""
    p = sub.add_parser("identify", help="excite the robot and identify each unit's friction and inertias (or a payload), kept by serial")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--example", choices=example_names(), metavar="NAME", help="a simulated rig of this example")
    g.add_argument("--bus", help="virtual:ASSEMBLY.yaml (simulated rig) or soem:IFNAME (a real bus)")
    scan_timeout(p)
    p.add_argument("--duration", type=bounded(6.0, MAX_EXCITATION_S), default=20.0,
                   help="excitation length in seconds (6 to 600, default 20)")
    p.add_argument("--payload", action="store_true", help="identify only a load held by the tool, everything else as modelled")
    p.add_argument("--out", required=True, help="folder for identification.json and fit.png")
    store_option(p)
    p.add_argument("--model-error", type=bounded(0.0, 0.2), default=0.0,
                   help="simulated rig: masses and inertias off by up to this fraction, CoMs by 0.04 m times it, "
                        "friction by 4 times it (per unit, seeded)")
    p.add_argument("--payload-kg", type=bounded(0.0, 20.0), default=0.0, help="simulated rig: a point mass the tool holds")
    p.add_argument("--seed", type=count(0, 2**32 - 1), default=0, help="of the excitation and the simulated rig's error")
    plant(p)
    add_record_option(p)
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(func=cmd_identify)

    p = sub.add_parser("modules", help="the units the module store knows: history and identified parameters, by serial")
    p.add_argument("serial", nargs="?", type=count(0, 2**32 - 1), help="one unit in detail")
    store_option(p)
    p.add_argument("--forget", type=count(0, 2**32 - 1), metavar="SERIAL", help="drop a unit's identifications")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_modules)
