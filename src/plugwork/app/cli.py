"""The ``plugwork`` command."""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
import traceback
from pathlib import Path

import numpy as np

from .. import __version__
from ..bus.backends import BusReading, read_assembly, read_bus
from ..bus.snapshot import load_snapshot
from ..catalog import load_catalog
from ..errors import PlugworkError
from ..examples import example_names, load_example
from ..limits import ENV_MAX_MODEL_MB
from ..model.bodies import JOINT_NAMES
from ..model.collisions import SAMPLES as COLLISION_SAMPLES
from ..model.ros2 import DEFAULT_PLUGIN
from ..topology import incidence_matrix, reconstruct
from ..documents import ensure_folder, publish_files
from .module_commands import store_location, store_of, store_option, units_of
from .options import (add_record_option, bounded, check_plot_path, count, finite_floats, package_path, plant_config,
                      plant_option, positive)


def _catalog(args):
    return load_catalog(args.catalog or ())


def _reading(args, catalog) -> BusReading:
    if getattr(args, "example", None):
        return read_assembly(load_example(args.example), catalog)
    if getattr(args, "snapshot", None):
        return BusReading(load_snapshot(args.snapshot), {}, Path(args.snapshot).stem)
    return read_bus(args.bus, catalog, scan_timeout=args.scan_timeout)


def _mounts(path: str | None) -> dict[int, float]:
    """A site file: unit serial -> mount rotation Ω in degrees (finite, within ±360)."""
    if not path:
        return {}
    from ..documents import read_document

    data = read_document(path, PlugworkError)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise PlugworkError(f"{path}: expected a mapping 'serial: omega_deg', got a {type(data).__name__}")
    out = {}
    for serial, deg in data.items():
        if isinstance(serial, bool) or not isinstance(serial, int) or not 0 <= serial <= 0xFFFFFFFF:
            raise PlugworkError(f"{path}: key {serial!r}: a unit serial is an integer 0..4294967295")
        if isinstance(deg, bool) or not isinstance(deg, (int, float)) or not math.isfinite(deg) or abs(deg) > 360:
            raise PlugworkError(f"{path}: serial {serial}: omega_deg must be a finite number within ±360, got {deg!r}")
        out[serial] = math.radians(deg)
    return out


def cmd_snapshot(args) -> int:
    """`plugwork snapshot`: print the bus snapshot."""
    sys.stdout.write(_reading(args, _catalog(args)).snapshot.to_json())
    return 0


def cmd_topology(args) -> int:
    """`plugwork topology`: parent and port of every slave of a snapshot (--aim: χ's incidence matrix)."""
    snapshot = load_snapshot(args.snapshot)
    tree = reconstruct(snapshot)
    aim = incidence_matrix(tree) if args.aim else None
    if args.json:
        rows = [{"position": p, "parent": q, "parent_port": k} for p, q, k in tree.edges()]
        print(json.dumps({"slaves": rows, **({"aim": aim.as_json()} if aim else {})}, indent=2))
    elif aim:
        print(aim.text({s.position: f"0x{s.product_code:08X}" for s in snapshot.slaves}))
    else:
        for n in tree.nodes:
            up = "master" if n.parent == 0 else f"slave {n.parent} port {n.parent_port}"
            print(f"slave {n.position:>3}  open ports {list(n.open_ports)}  on {up}")
    return 0


def cmd_discover(args) -> int:
    """`plugwork discover`: the model files of what is on the bus, as a new version."""
    from ..model import build_robot

    catalog = _catalog(args)
    reading = _reading(args, catalog)
    mounts = {**reading.mounts, **_mounts(args.mounts)}
    robot = build_robot(reading.snapshot, catalog, mounts=mounts, name=args.name, units=units_of(store_of(args)),
                        joint_names=args.joint_names)
    robot.disabled_collisions(samples=args.collision_samples)
    files = robot.files(args.hardware_plugin if args.ros2_control else None)
    folder = publish_files(Path(args.out), files)
    current = Path(args.out) / "current"
    if args.json:
        print(json.dumps({"robot": robot.name, "dof": robot.dof, "mass_kg": robot.mass, "folder": str(folder),
                          "current": str(current), "files": sorted(files),
                          "chains": [{"name": c.name, "tip": c.tip, "joints": list(c.joints), "tool": c.tool_kind}
                                     for c in robot.chains],
                          **robot.network_json()}))
        return 0
    print(robot.summary())
    print(f"wrote {', '.join(files)} into {folder} (now {current} -> {folder.name})")
    return 0


def _one_cycle_at_least(args) -> None:
    if args.duration * args.rate < 1:
        raise PlugworkError(f"--duration {args.duration:g}: shorter than one cycle at --rate {args.rate:g} Hz")


def cmd_sim(args) -> int:
    """`plugwork sim`: a closed-loop move on the MuJoCo plant."""
    from ..control import PAPER_STACK, load_stack
    from ..model import build_robot
    from ..sim import ModelErrorSpec
    from .simulate import plot, record, simulate

    _one_cycle_at_least(args)
    target = finite_floats(args.target, (3, 6), "--target", bound=10.0) if args.target else None
    offset = finite_floats(args.offset, (3,), "--offset", bound=10.0) if args.offset else None
    plot_path = check_plot_path(args.plot) if args.plot else None
    catalog = _catalog(args)
    reading = _reading(args, catalog)
    robot = build_robot(reading.snapshot, catalog, mounts={**reading.mounts, **_mounts(args.mounts)})
    spec = load_stack(args.stack) if args.stack else PAPER_STACK
    error = ModelErrorSpec(mass=args.model_error, inertia=args.model_error, com=args.model_error * 0.1, seed=args.seed)
    config = plant_config(args, rate_hz=args.rate, friction=not args.no_friction, model_error=error, seed=args.seed)
    result = simulate(robot, spec, config, args.duration, target=target, offset=offset, frame=args.frame)
    if plot_path:
        plot(result, plot_path)
    recorded = record(result, args.record) if args.record else None
    if args.json:
        print(json.dumps({**result.figures(), **({"recording": recorded.to_json()} if recorded else {})}))
    else:
        print(f"{reading.label}: {result.summary()}")
        if plot_path:
            print(f"wrote {plot_path}")
        if recorded:
            print(recorded.said())
    return 0


def cmd_demo(args) -> int:
    """`plugwork demo`: the paper's experiment, then identified."""
    from .demo import Progress, run_demo

    out = Path(args.out)
    record = None if args.no_record else (args.record or out / "run.mcap")
    report = run_demo(_catalog(args), out, quick=args.quick, drawing=args.drawing, progress=Progress(enabled=not args.json),
                      plant=plant_config(args), record=record, over_soem=args.over_soem)
    if args.json:
        print(json.dumps(report.to_json()))
    else:
        print(report.table())
        print(f"model error of the plant: {report.model_error}")
        world = report.plant["profile"] + (f", set for every module: {report.plant['overrides']}" if report.plant["overrides"] else "")
        print(f"plant: {world}; teaching recorded {report.teaching['points']} points, at most "
              f"{report.teaching['max_error_mm']:.2f} mm from the pen's true tip")
        ident = report.identification
        print(f"identification: {ident['samples']} samples, condition number {ident['condition_number']:.0f}; "
              f"parameters kept by serial in {out / ident['store']}")
        plots = dict.fromkeys(str(out / r.plot) for r in report.runs)
        print(f"wrote {out / 'report.json'}, plots {', '.join(plots)}, models {', '.join(report.folders)}")
        if report.recording is not None:
            print(report.recording["said"] + f" (plugwork replay {report.recording['path']})")
    return 0


def _event(text: str, duration: float):
    """T:plug:LABEL:MODULE:PARENT.CONNECTOR | T:insert:LABEL:MODULE:PARENT.CONNECTOR | T:unplug:LABEL"""
    parts = text.split(":")
    try:
        t, kind = float(parts[0]), parts[1]
    except (ValueError, IndexError):
        t, kind = math.nan, ""
    if kind == "unplug" and len(parts) == 3:
        event = (t, kind, (parts[2],))
    elif kind in ("plug", "insert") and len(parts) == 5 and "." in parts[4]:
        parent, connector = parts[4].split(".", 1)
        event = (t, kind, (parts[2], parts[3], parent, connector))
    else:
        raise PlugworkError(
            f"--event {text!r}: expected T:plug:LABEL:MODULE:PARENT.CONNECTOR, T:insert:… or T:unplug:LABEL"
        )
    if not 0 <= t <= duration:  # also refuses nan and inf
        raise PlugworkError(f"--event {text!r}: time {parts[0]} is outside the run (0 to --duration {duration:g} s)")
    return event


def _check_events(assembly, catalog, events) -> None:
    """Apply the events to the assembly on paper first: a mistake is refused before anything runs."""
    from ..assembly import changed
    from ..bus.slave.virtual import build_virtual_bus

    for t, kind, what in events:
        where = f"--event at {t:g} s ({kind} {' '.join(what)})"
        try:
            assembly = changed(assembly, kind, *what)
            build_virtual_bus(assembly, catalog)
        except PlugworkError as e:
            raise PlugworkError(f"{where}: {e}") from None


def _prepared(rig, events) -> list:
    """The rig's change for each event, in order, each built on the one before."""
    from ..assembly import changed

    assembly, out = rig.assembly, []
    for _, kind, what in events:
        assembly = changed(assembly, kind, *what)
        out.append(rig.prepare_assembly(assembly))
    return out


def cmd_run(args) -> int:
    """`plugwork run`: the runtime, with modules plugged and unplugged as the events say."""
    from ..catalog import LiveCatalog
    from ..control import PAPER_STACK, load_stack
    from ..control.controller import warm_up
    from ..record import recording
    from ..runtime import ControllerPlugin, HistoryPlugin, Runtime
    from ..bus.slave.virtual import mounts_of
    from ..sim.rig import VirtualRig

    _one_cycle_at_least(args)
    catalog = _catalog(args)
    events = sorted((_event(e, args.duration) for e in args.event or ()), key=lambda e: e[0])
    mounts = _mounts(args.mounts)
    if args.out:
        ensure_folder(Path(args.out))
    if args.bus:
        kind, _, ifname = args.bus.partition(":")
        if kind != "soem" or not ifname or events:
            raise PlugworkError("run --bus takes soem:IFNAME (plug modules on the real or emulated bus, not with --event)")
        from ..bus.master.soem import catalog_backend

        backend = catalog_backend(ifname, catalog, scan_timeout=args.scan_timeout, trust_catalog=args.trust_catalog,
                                  period_s=1.0 / args.rate)
    else:
        rig_catalog = load_catalog([*(args.catalog or ()), *args.rig_catalog]) if args.rig_catalog else catalog
        assembly = load_example(args.example)
        _check_events(assembly, rig_catalog, events)
        backend = VirtualRig(assembly, rig_catalog, plant_config(args, rate_hz=args.rate))
        mounts = {**mounts_of(assembly), **mounts}  # the rig's own file knows Ω; --mounts overrides
    if args.watch_hz > args.rate:
        raise PlugworkError(f"--watch-hz {args.watch_hz:g}: the bus cannot be polled faster than the loop runs (--rate {args.rate:g})")
    control = ControllerPlugin(load_stack(args.stack) if args.stack else PAPER_STACK)
    warm_up()
    store = store_of(args)
    # the catalog folders are followed: a module description added or fixed while it runs is used
    record = recording(args.record)
    rt = Runtime(backend, LiveCatalog.following(catalog), [control, HistoryPlugin(store), *filter(None, [record])],
                 rate_hz=args.rate, watch_hz=args.watch_hz, out=args.out, mounts=mounts, realtime=args.realtime,
                 store=store)
    # the rig after each event is built before the loop starts: a person bolts a module on
    # in no time, and building it must not stall a loop paced to the wall clock
    changes = _prepared(backend, events) if events else []
    from ..runtime.priority import realtime

    try:
        with realtime(args.realtime):
            rt.start()
            for (t, _, _), apply in zip(events, changes):
                rt.run(max(0.0, t - rt.time))
                apply()
            rt.run(max(0.0, args.duration - rt.time))
    finally:
        rt.stop()
        if hasattr(backend, "close"):
            backend.close()
    rows = [
        {"time_s": r.time, "ok": r.ok, "dof": [r.dof_before, r.dof_after], "phases_ms": r.phases_ms,
         "folder": str(r.folder) if r.folder else None, "reason": r.reason}
        for r in rt.reconfigurations
    ]
    cycle = np.array(rt.stats.cycle_s) * 1e6
    stats = {"cycles": rt.stats.cycles, "cycle_us_median": float(np.median(cycle)), "cycle_us_p99": float(np.percentile(cycle, 99)),
             "overruns": rt.stats.overruns, "holding": rt.holding, "hold_reason": rt.hold_reason}
    if args.realtime and rt.stats.period_s:
        stats["jitter_us_p99"] = float(np.percentile(rt.stats.jitter_us(rt.period), 99))
    if record is not None:
        stats["recording"] = record.summary.to_json()
    if args.json:
        print(json.dumps({"reconfigurations": rows, "loop": stats, "robot": rt.api.describe()}))
        return 0
    for r in rows:
        phases = ", ".join(f"{k} {v:.2f}" for k, v in r["phases_ms"].items())
        status = f"-> {r['folder']}" if r["ok"] else f"HELD: {r['reason']}"
        print(f"t={r['time_s']:7.3f} s  {r['dof'][0]} -> {r['dof'][1]} DOF  [{phases}] ms  {status}")
    print(f"loop: {stats['cycles']} cycles, median {stats['cycle_us_median']:.0f} us, p99 {stats['cycle_us_p99']:.0f} us"
          + (f", jitter p99 {stats['jitter_us_p99']:.0f} us, {stats['overruns']} overruns" if "jitter_us_p99" in stats else ""))
    print(f"robot now: {rt.robot.dof} DOF, chains " + ", ".join(f"{c.name} ({c.tip}, {len(c.joints)} joints)" for c in rt.api.chains)
          + (f"; HOLDING: {rt.hold_reason}" if rt.holding else ""))
    if record is not None:
        print(stats["recording"]["said"])
    return 0


def cmd_serve(args) -> int:
    """`plugwork serve`: the robot with its web app and API."""
    from ..service.loop_process import LoopHost, LoopRecipe
    from ..service.server import ServeOptions, host_for, make_token, serve

    token = make_token(args.token)
    if args.out:
        ensure_folder(Path(args.out))
    opts = ServeOptions(args.host, args.port, token, Path(args.out) if args.out else None, args.rate, args.watch_hz,
                        args.scan_timeout, store_location(args), plant_config(args, objects=tuple(
                            o.model_copy(update={"name": f"object{i + 1}"}) for i, o in enumerate(args.object))),
                        args.record, args.foxglove, tuple(args.allow_host))
    if args.loop == "thread":  # the service's interpreter: for comparison (bench app --loop thread)
        host = host_for(args.example, args.bus, _catalog(args), opts, _mounts(args.mounts))
    else:
        host = LoopHost(LoopRecipe(args.example, args.bus, tuple(args.catalog or ()), opts, _mounts(args.mounts)))
    serve(host, opts, token)
    return 0


def cmd_emulate(args) -> int:
    """`plugwork emulate`: a simulated robot's EtherCAT ring on a network interface."""
    from ..assembly import load_assembly
    from ..bus.wire.emulator import Faults
    from ..sim import PlantConfig
    from ..sim.rig import VirtualRig
    from .emulate import Emulator

    assembly = load_assembly(args.assembly) if args.assembly else load_example(args.example)
    profile, overrides = args.plant or ("realistic", {})
    rig = VirtualRig(assembly, _catalog(args), PlantConfig(profile=profile, overrides=overrides, drive_loop=args.drive_loop,
                                                           **({"model_error": args.model_error} if args.model_error else {})))
    faults = Faults(drop=args.drop, delay=args.delay, delay_ms=args.delay_ms, bad_wkc=args.bad_wkc,
                    stuck=set(args.stuck or ()), seed=args.seed, no_dc=args.no_dc)
    emulator = Emulator(rig, faults, plant=args.plant is not None, lockstep=args.lockstep)
    control = Path(args.control) if args.control else None
    if args.realtime:  # modules answer in hardware: a busy machine must not delay them
        from ..runtime.priority import realtime_thread

        realtime_thread()
    print(f"emulating {assembly.name} ({len(rig.bus.ring())} slaves) on {args.iface}", flush=True)
    emulator.serve(args.iface, control)
    return 0


def cmd_drawing(args) -> int:
    """Read a drawing as the demo would, and say what it holds (before a robot draws it)."""
    from ..drawing import load_drawing

    plot_path = check_plot_path(args.plot) if args.plot else None
    strokes = load_drawing(args.drawing)
    allp = np.vstack(strokes)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    info = {"drawing": args.drawing, "strokes": len(strokes), "points": int(len(allp)),
            "extent": [float(hi[0] - lo[0]), float(hi[1] - lo[1])]}
    if plot_path:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 5))
        for stroke in strokes:
            ax.plot(stroke[:, 0], stroke[:, 1], lw=1)
        ax.set_aspect("equal")
        ax.set_title(f"{Path(args.drawing).name}: {len(strokes)} strokes, {len(allp)} points")
        fig.savefig(plot_path, dpi=100, format=plot_path.suffix.lower().lstrip("."))
        plt.close(fig)
    if args.json:
        print(json.dumps(info))
    else:
        print(f"{args.drawing}: {info['strokes']} stroke(s), {info['points']} points, "
              f"extent {info['extent'][0]:.4g} x {info['extent'][1]:.4g} (drawing units; scaled into the sheet)")
        if plot_path:
            print(f"wrote {plot_path}")
    return 0


def cmd_replay(args) -> int:
    """`plugwork replay`: what a recording holds, and its drawings plotted."""
    from ..record.replay import plot_drawings, read_recording

    plot_path = check_plot_path(args.plot) if args.plot else None
    replay = read_recording(args.file)
    if plot_path:
        plot_drawings(replay, plot_path)
    if args.json:
        print(json.dumps(replay.to_json()))
    else:
        print(replay.summary())
        if plot_path:
            print(f"wrote {plot_path}")
    return 0


def cmd_examples(args) -> int:
    """`plugwork examples`: the shipped assemblies."""
    print(json.dumps(example_names()) if args.json else "\n".join(example_names()))
    return 0


def cmd_catalog(args) -> int:
    """`plugwork catalog`: list the modules, or import those of other tools."""
    if args.action == "import":
        return _catalog_import(args)
    catalog = _catalog(args)
    modules = sorted(catalog.by_code.items(), key=lambda kv: kv[1].name)
    if args.json:
        print(json.dumps([{"name": d.name, "product_code": code, "kind": d.kind, "summary": d.summary,
                           "identifier": d.identifier.model_dump(), "source": str(catalog.sources[code])}
                          for code, d in modules]))
        return 0
    for code, d in modules:
        print(f"{d.name:<18} 0x{code:08X}  {d.kind:<8} {d.summary}  [{catalog.sources[code]}]")
    return 0


def _catalog_import(args) -> int:
    from ..catalog.importing import Mapping, import_modules, write_catalog

    modules, notes = import_modules(args.format, [Path(f) for f in args.files], Mapping.load(args.mapping),
                                    tuple(args.device or ()), dict(args.package_path or ()))
    written = write_catalog(modules, Path(args.out))
    if args.json:
        print(json.dumps({"written": [str(p) for p in written], "notes": notes}))
        return 0
    for note in notes:
        print(f"note: {note}")
    print(f"wrote {len(written)} module description(s) into {args.out}: {', '.join(p.name for p in written)}")
    return 0


def cmd_design(args) -> int:
    """`plugwork design`: the assemblies that meet a task, best first."""
    from ..design import check_task, design, load_task, workers, write_report
    from ..design.report import table
    from ..examples import task_path

    path = task_path(args.task)
    task = load_task(path)
    if args.seed is not None:
        task = task.model_copy(update={"seed": args.seed})
    catalog = _catalog(args)
    check_task(task, catalog, str(path))  # before the out folder is made or any worker starts
    ensure_folder(Path(args.out))
    tty = sys.stderr.isatty() and not args.json

    def progress(done: int, budget: int, best) -> None:
        if tty:
            shown = f"best: {best.candidate.size} modules, {best.candidate.key}" if best else "none yet"
            sys.stderr.write(f"\r[plugwork design] {done}/{budget} evaluations, {shown}"[:160].ljust(160))
            sys.stderr.flush()

    if tty:
        sys.stderr.write("[plugwork design] loading the compiled kernels (a machine's first run compiles them: ~20 s)\n")
    try:
        result = design(task, catalog, top=args.top, budget=args.budget, method=args.method, progress=progress,
                        pools=lambda t: workers(t, catalog, args.workers, args.ray))
    finally:
        if tty:
            sys.stderr.write("\n")
    report = write_report(result, task, catalog, Path(args.out))
    if args.json:
        print(json.dumps(report))
    else:
        print(table(report))
        print(f"wrote {len(result.best)} assembly file(s) and report.json into {args.out}"
              + (f"; build the best with: plugwork discover --bus virtual:{Path(args.out) / 'design_1.yaml'}"
                 if result.best else ""))
    return 0


def cmd_bench(args) -> int:
    """`plugwork bench NAME`: run a benchmark and print its figures."""
    from ..bench import run

    figures = run(args.name, args)
    if args.json:
        print(json.dumps({k: v for k, (v, _) in figures.items()}))
    else:
        for key, (value, unit) in figures.items():
            shown = value if isinstance(value, str) else f"{value:.6g}"
            print(f"{key}: {shown} {unit}".rstrip())
    return 0


def _bus_source(p: argparse.ArgumentParser, required: bool = True) -> argparse._MutuallyExclusiveGroup:
    g = p.add_mutually_exclusive_group(required=required)
    g.add_argument("--bus", help="bus to read: virtual:ASSEMBLY.yaml or soem:IFNAME (a real master)")
    g.add_argument("--example", choices=example_names(), metavar="NAME", help="a shipped example assembly")
    _scan_timeout(p)
    return g


def _scan_timeout(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scan-timeout", type=positive(MAX_DURATION_S), default=10.0, metavar="S",
                   help="soem: seconds to read the bus until two readings agree (default 10)")


def _plant(p: argparse.ArgumentParser, *, drive_loop: bool = True) -> None:
    p.add_argument("--plant", type=plant_option, default=("realistic", {}), metavar="realistic|ideal|FILE.yaml",
                   help="the simulated world: realistic (default: encoders, torque sensors, a cycle of delay and "
                        "friction beyond the model's law, from each module's plant section), ideal (as the model "
                        "has it), or a YAML file of plant keys set for every module")
    if drive_loop:
        p.add_argument("--drive-loop", action="store_true",
                       help="simulated drives run their own link-torque loop (the catalog's drive section), "
                            "which compensates joint friction down to a residual")


def _table_object(text: str):
    """--object X,Y[,SIDE]: a box resting on the table."""
    from ..sim.tools import SimObject

    try:
        x, y, *side = finite_floats(text, (2, 3), "--object", bound=5.0)
    except PlugworkError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    side = side[0] if side else 0.04
    if not 0.005 <= side <= 0.5:
        raise argparse.ArgumentTypeError(f"--object {text}: a side within 0.005..0.5 m")
    return SimObject(size=(side,) * 3, position=(x, y, side / 2))


def _emulated_plant(text: str):
    """emulate's --plant: None (no plant behind the process data) or (profile, overrides)."""
    if text == "none":
        return None
    return plant_option("realistic" if text == "mujoco" else text)


def _model_error(text: str):
    """emulate's --model-error: how the plant's bodies differ from the catalog, as JSON (ModelErrorSpec)."""
    from pydantic import ValidationError

    from ..sim import ModelErrorSpec

    try:
        return ModelErrorSpec.model_validate_json(text)
    except ValidationError as e:
        raise argparse.ArgumentTypeError("; ".join(f"{'.'.join(map(str, x['loc'])) or 'value'}: {x['msg']}"
                                                   for x in e.errors())) from None


def _robot_name(text: str) -> str:
    if not re.fullmatch(r"[A-Za-z0-9_.\-]{1,64}", text):
        raise argparse.ArgumentTypeError(f"1 to 64 letters, digits, '_', '.' or '-', got {text!r}")
    return text


class _Parser(argparse.ArgumentParser):
    """argparse that reports mistakes the way every other plugwork error is reported."""

    def error(self, message: str):
        print(f"plugwork: error: {self.prog}: {message}\n  (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


#: bounds of the run options (documented in --help)
MAX_DURATION_S = 3600.0
MIN_RATE_HZ, MAX_RATE_HZ = 10.0, 10_000.0


def parser() -> argparse.ArgumentParser:
    """The command line (every command, its options and their bounds)."""
    from ..bench import NAMES

    top = _Parser(prog="plugwork", description="Plug-and-work modular robots without ROS.")
    top.add_argument("--version", action="version", version=f"plugwork {__version__}")
    top.add_argument("--catalog", action="append", metavar="DIR", help="catalog folder layered over the default (repeatable)")
    top.add_argument("--max-model-mb", type=positive(1e9), metavar="MIB",
                     help="refuse robots whose dynamics would need more memory (default 1024; env PLUGWORK_MAX_MODEL_MB)")
    sub = top.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("snapshot", help="print the bus snapshot (JSON)")
    _bus_source(p)
    p.set_defaults(func=cmd_snapshot)

    p = sub.add_parser("topology", help="rebuild parent and parent port of every slave from a snapshot")
    p.add_argument("snapshot")
    p.add_argument("--aim", action="store_true", help="print χ as its assembly incidence matrix (the paper's Sec. III-B): "
                                                   "a row per slave, a column per connection, the slave's port in it")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_topology)

    p = sub.add_parser("discover", help="write robot.urdf, robot.srdf, robot.mjcf.xml and network.json for what is on the bus")
    g = _bus_source(p)
    g.add_argument("--snapshot", help="a saved bus snapshot (JSON)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--mounts", help="YAML mapping of unit serial to mount rotation omega in degrees")
    p.add_argument("--name", type=_robot_name, default="plugwork", help="robot name in the URDF/SRDF (letters, digits, _ . -)")
    store_option(p)
    p.add_argument("--json", action="store_true", help="print the robot, its chains, slaves and joints as one JSON object")
    p.add_argument("--ros2-control", action="store_true",
                   help="add a <ros2_control> block to the URDF (effort commands; position, velocity, effort states) "
                        "and write MoveIt's joint_limits.yaml")
    p.add_argument("--hardware-plugin", default=DEFAULT_PLUGIN, metavar="PLUGIN",
                   help=f"the ros2_control hardware plugin the block names (default {DEFAULT_PLUGIN})")
    p.add_argument("--collision-samples", type=count(0, 1_000_000), default=COLLISION_SAMPLES, metavar="N",
                   help=f"random poses for the SRDF's collision matrix (default {COLLISION_SAMPLES}, as MoveIt's Setup "
                        "Assistant; cached by configuration; 0: adjacent links only)")
    p.add_argument("--joint-names", choices=JOINT_NAMES, default="depth",
                   help="depth: A_m2_joint, by the module's place in the tree (default); serial: joint_1003, by "
                        "the unit, so that a name follows the physical module wherever it is plugged")
    p.set_defaults(func=cmd_discover)

    p = sub.add_parser("sim", help="closed-loop simulation: the stack of tasks on the MuJoCo plant")
    g = _bus_source(p)
    g.add_argument("--snapshot", help="a saved bus snapshot (JSON)")
    p.add_argument("--stack", help="stack spec YAML (default: the paper's)")
    move = p.add_mutually_exclusive_group(required=True)
    move.add_argument("--target", help="x,y,z[,roll,pitch,yaw] of the frame in the base frame (m, rad)")
    move.add_argument("--offset", help="dx,dy,dz from the frame's position at the home pose (m)")
    p.add_argument("--frame", help="task frame to move (default: the first, ee_A)")
    p.add_argument("--duration", type=positive(MAX_DURATION_S), default=3.0, help="seconds of simulated time (at most 3600)")
    p.add_argument("--rate", type=bounded(MIN_RATE_HZ, MAX_RATE_HZ), default=1000.0, help="control and plant rate (Hz, 10 to 10000)")
    p.add_argument("--model-error", type=bounded(0.0, 0.5), default=0.0, help="relative error of the plant's masses and inertias (0 to 0.5)")
    p.add_argument("--no-friction", action="store_true", help="plant without joint friction")
    _plant(p)
    p.add_argument("--mounts", help="YAML mapping of unit serial to mount rotation omega in degrees")
    p.add_argument("--seed", type=count(0, 2**32 - 1), default=0)
    p.add_argument("--plot", help="write reference vs actual per axis to this PNG")
    add_record_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object of figures")
    p.set_defaults(func=cmd_sim)

    p = sub.add_parser("demo", help="the paper's experiment in simulation: draw, get refused, plug a joint, draw")
    p.add_argument("--out", default="plugwork-demo", help="output folder (models, plots, report.json)")
    p.add_argument("--quick", action="store_true", help="a shorter drawing on half-size sheets (for CI)")
    p.add_argument("--drawing", help="a built-in drawing name or an SVG file")
    p.add_argument("--json", action="store_true", help="print the report as JSON instead of the table")
    add_record_option(p, " (default: run.mcap in the output folder)")
    p.add_argument("--no-record", action="store_true", help="do not record the run")
    p.add_argument("--over-soem", action="store_true",
                   help="the arm with CiA 402 drives behind a real master: SOEM against plugwork's ESC emulator on a "
                        "veth pair, in a network namespace (root); the default is the virtual bus")
    _plant(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("run", help="the runtime on a simulated rig (or a SOEM bus), following modules plugged in and out")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--example", choices=example_names(), metavar="NAME", help="a simulated rig of this example")
    g.add_argument("--bus", help="soem:IFNAME: a real master (process data in OP)")
    _scan_timeout(p)
    p.add_argument("--event", action="append", metavar="T:KIND:…",
                   help="at T seconds: plug:LABEL:MODULE:PARENT.CONNECTOR, insert:… (between parent and its child) or unplug:LABEL")
    p.add_argument("--duration", type=positive(MAX_DURATION_S), default=2.0, help="seconds (at most 3600)")
    p.add_argument("--rate", type=bounded(MIN_RATE_HZ, MAX_RATE_HZ), default=1000.0, help="loop rate (Hz, 10 to 10000)")
    p.add_argument("--watch-hz", type=bounded(0.01, MAX_RATE_HZ), default=5.0, help="bus polling rate (Hz, 0.01 to --rate)")
    p.add_argument("--mounts", help="YAML mapping of unit serial to mount rotation omega in degrees")
    p.add_argument("--stack", help="stack spec YAML (default: the paper's)")
    p.add_argument("--out", help="write every model version into this folder")
    p.add_argument("--rig-catalog", action="append", default=[], metavar="DIR",
                   help="modules that exist physically but that plugwork's catalog may lack")
    p.add_argument("--trust-catalog", action="store_true",
                   help="with --bus soem: a CiA 402 drive whose units disagree with its description runs on the "
                        "description's (default: the drive's own, the disagreement reported)")
    p.add_argument("--realtime", action="store_true", help="pace the loop to the wall clock")
    _plant(p)
    store_option(p)
    add_record_option(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("serve", help="run the robot with a web app and a network API (default: the arm4_pen example, simulated)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--example", choices=example_names(), metavar="NAME", help="a simulated rig of this example (default arm4_pen)")
    g.add_argument("--bus", help="virtual:ASSEMBLY.yaml (simulated rig) or soem:IFNAME (a real bus)")
    _scan_timeout(p)
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="a host name requests may give besides --host and the loopback names (a DNS name or an "
                        "address other machines use); others are refused, against DNS rebinding")
    p.add_argument("--port", type=count(1, 65535), default=8321)
    p.add_argument("--token", help="the access token (default: $PLUGWORK_TOKEN, else a random one)")
    p.add_argument("--out", help="write every model version into this folder")
    p.add_argument("--mounts", help="YAML mapping of unit serial to mount rotation omega in degrees")
    p.add_argument("--rate", type=bounded(MIN_RATE_HZ, MAX_RATE_HZ), default=1000.0, help="loop rate (Hz)")
    p.add_argument("--watch-hz", type=bounded(0.01, MAX_RATE_HZ), default=5.0, help="bus polling rate (Hz)")
    p.add_argument("--loop", choices=("process", "thread"), default="process",
                   help="where the robot's loop runs: its own process (default), or a thread of the service's "
                        "(whose web server then shares its interpreter; for comparison)")
    _plant(p, drive_loop=False)
    p.add_argument("--object", action="append", default=[], type=_table_object, metavar="X,Y[,SIDE]",
                   help="a box on the simulated table for a gripper to pick up: its centre's x, y (m, world "
                        "frame) and its side (m, default 0.04); repeatable")
    store_option(p)
    add_record_option(p)
    p.add_argument("--foxglove", nargs="?", const=8765, type=count(0, 65535), metavar="PORT",
                   help="show the robot live in Foxglove (its WebSocket protocol, default port 8765) on the --host "
                        "address: joint states, /tf, the URDF, events. This protocol has no token: anyone who "
                        "reaches the port sees the robot (but cannot command it)")
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("emulate", help="serve a simulated robot's EtherCAT ring on a network interface")
    p.add_argument("--iface", required=True)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--example", choices=example_names(), metavar="NAME")
    src.add_argument("--assembly", help="assembly YAML")
    p.add_argument("--plant", type=_emulated_plant, default=None, metavar="none|mujoco|realistic|ideal|FILE.yaml",
                   help="couple process data to the MuJoCo plant: mujoco (or realistic) with real modules' sensors, "
                        "delay and friction, ideal as the model has them, a YAML file of plant keys (default none)")
    p.add_argument("--control", help="Unix socket for commands: plug/insert/unplug/load/stuck/drop/quit")
    p.add_argument("--drop", type=bounded(0.0, 0.99), default=0.0, help="fraction of frames to drop")
    p.add_argument("--delay", type=bounded(0.0, 0.99), default=0.0, help="fraction of frames to answer late")
    p.add_argument("--delay-ms", type=bounded(0.0, 10_000.0), default=5.0, help="how late (ms)")
    p.add_argument("--bad-wkc", type=bounded(0.0, 0.99), default=0.0, help="fraction of frames with a wrong working counter")
    p.add_argument("--stuck", type=count(1, 65535), action="append", help="ring position of a slave that never reaches OP")
    p.add_argument("--seed", type=count(0, 2**32 - 1), default=0)
    p.add_argument("--no-dc", action="store_true", help="ESCs without distributed clocks (the bus runs in free run)")
    p.add_argument("--drive-loop", action="store_true", help="the drives run their own link-torque loop")
    p.add_argument("--model-error", type=_model_error, default=None, metavar="JSON",
                   help='how the plant\'s bodies and friction differ from the catalog, e.g. {"mass": 0.05, "seed": 7} '
                        "(keys mass, com, inertia, friction, seed; default none)")
    p.add_argument("--realtime", action="store_true",
                   help="serve under real-time priority where allowed, as hardware answers: a busy machine does not delay it")
    p.add_argument("--lockstep", action="store_true",
                   help="the plant waits for a late master (up to 0.1 s) and keeps its own time, for tests of the master "
                        "on a busy machine; hardware never waits (default: the wall clock's time)")
    p.set_defaults(func=cmd_emulate)

    p = sub.add_parser("drawing", help="read a drawing (built-in name or SVG file) and say what it holds")
    p.add_argument("drawing", help="built-in name (square, circle, star, house, star_in_circle) or FILE.svg")
    p.add_argument("--plot", help="draw its strokes into this image file")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_drawing)

    p = sub.add_parser("replay", help="what a recording (--record FILE.mcap) holds; --plot draws its drawings")
    p.add_argument("file", metavar="FILE.mcap")
    p.add_argument("--plot", help="write each drawing's reference, pen trace and error to this image")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("examples", help="list the shipped example assemblies")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_examples)

    p = sub.add_parser("catalog", help="list the modules of the catalog, or import module descriptions of other tools")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_catalog, action=None)
    actions = p.add_subparsers(dest="action", parser_class=_Parser)
    imp = actions.add_parser("import", help="convert CONCERT (modular_hhcm YAML) or Timor (JSON) modules, or a vendor's "
                                            "ESI file (ETG.2000 XML), into catalog files")
    imp.add_argument("--format", required=True, choices=("concert", "timor", "esi"))
    imp.add_argument("files", nargs="+", metavar="FILE")
    imp.add_argument("--mapping", help="YAML: per source module its identifier and ESC wiring (escs: chain for one ESC "
                                       "in a chain), optional name, acceleration limit, home; connector sizes and types. "
                                       "For ESI: per device type its identifier, ports, connectors, bodies, joint")
    imp.add_argument("--device", action="append", metavar="TYPE", help="ESI: import this device type only (repeatable)")
    imp.add_argument("--package-path", action="append", type=package_path, metavar="NAME=DIR",
                     help="where package NAME is, for meshes named package://NAME/... (repeatable); the meshes "
                          "are copied into the catalog folder")
    imp.add_argument("--out", required=True, help="folder for the catalog files (use it with --catalog DIR)")
    imp.add_argument("--json", action="store_true")
    imp.set_defaults(func=cmd_catalog, action="import")

    from . import bus_commands, module_commands

    module_commands.add_parsers(sub, _scan_timeout, _plant)
    bus_commands.add_parsers(sub, _scan_timeout)

    p = sub.add_parser("design", help="search the catalog for the assemblies that meet a task (points, tool, payload), best first")
    p.add_argument("task", metavar="TASK", help="task file (YAML), or a shipped task: sheet1, sheet2")
    p.add_argument("--top", type=count(1, 100), default=5, metavar="K", help="proposals to return (default 5)")
    p.add_argument("--budget", type=count(1, 10_000_000), default=3000, metavar="N",
                   help="most candidates to evaluate (default 3000); a smaller space is searched exhaustively")
    p.add_argument("--method", choices=("auto", "exhaustive", "beam"), default="auto",
                   help="auto: exhaustive when the space fits the budget, else beam search")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=count(1, 1024), default=1, metavar="N", help="local worker processes (default 1)")
    where.add_argument("--ray", metavar="auto|ADDRESS",
                       help="evaluate on Ray: auto starts a local Ray, an address joins a cluster (pip install 'plugwork[cluster]')")
    p.add_argument("--seed", type=count(0, 2**32 - 1), metavar="N", help="seed of the IK's random restarts (default: the task's, 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for design_1.yaml…, report.json, report.txt")
    p.add_argument("--json", action="store_true", help="print report.json instead of the table")
    p.set_defaults(func=cmd_design)

    p = sub.add_parser("bench", help="run a benchmark and print its figures")
    p.add_argument("name", choices=NAMES)
    p.add_argument("--json", action="store_true", help="one JSON object instead of key: value lines")
    p.add_argument("--repeat", type=count(0, 10_000), default=0, help="repetitions (0: the benchmark's default)")
    p.add_argument("--case", help="faults: one case only (loss, hotplug, cable, power, frames, changes, unknown)")
    p.add_argument("--example", metavar="NAME", help="faults: the arm, arm4_pen (default) or arm4_cia402 (CiA 402 drives)")
    p.add_argument("--lockstep", action="store_true",
                   help="faults: the emulated twin waits for a late master, as the tests run it (default: the wall clock)")
    p.add_argument("--sweep", action="store_true", help="identify: the error against sensor noise and friction mismatch")
    p.add_argument("--loop", choices=("process", "thread"), help="app: where the served robot's loop runs (default process)")
    p.add_argument("--plot", help="identify --sweep: the plot's file (default identify_sweep.png)")
    p.set_defaults(func=cmd_bench)
    return top


def main(argv: list[str] | None = None) -> int:
    """Exit codes: 0 done, 2 a user mistake (one line naming where), 1 an internal failure
    (one line naming the log with the traceback), 130 interrupted. A closed pipe ends quietly."""
    try:
        args = parser().parse_args(argv)
    except SystemExit as e:  # --help, or a mistake _Parser has reported
        return int(e.code or 0)
    saved = os.environ.get(ENV_MAX_MODEL_MB)
    if args.max_model_mb is not None:  # for this command only (main may be called again in-process)
        os.environ[ENV_MAX_MODEL_MB] = repr(args.max_model_mb)
    try:
        code = args.func(args)
        sys.stdout.flush()
        return code
    except PlugworkError as e:
        print(f"plugwork: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (`plugwork catalog | head -1`)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as e:
        if e.filename is None:
            return _internal(e)
        print(f"plugwork: error: {e.filename}: {e.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("plugwork: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a defect of plugwork, not of the input
        return _internal(e)
    finally:
        if saved is None:
            os.environ.pop(ENV_MAX_MODEL_MB, None)
        else:
            os.environ[ENV_MAX_MODEL_MB] = saved


def _internal(e: BaseException) -> int:
    fd, log = tempfile.mkstemp(prefix="plugwork-crash-", suffix=".log")
    with os.fdopen(fd, "w") as fh:
        fh.write(f"plugwork {' '.join(sys.argv[1:])}\n\n")
        traceback.print_exception(e, file=fh)
    print(f"plugwork: internal error: {type(e).__name__}: {str(e)[:200]} (traceback in {log}; please report it)",
          file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
