"""The ``plugwork`` command."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import yaml

from ..bus.backends import BusReading, read_assembly, read_bus
from ..bus.snapshot import load_snapshot
from ..catalog import load_catalog
from ..errors import PlugworkError
from ..examples import example_names, load_example
from ..topology import reconstruct
from ..documents import write_all


def _catalog(args):
    return load_catalog(args.catalog or ())


def _reading(args, catalog) -> BusReading:
    if getattr(args, "example", None):
        return read_assembly(load_example(args.example), catalog)
    if getattr(args, "snapshot", None):
        return BusReading(load_snapshot(args.snapshot), {}, Path(args.snapshot).stem)
    return read_bus(args.bus, catalog)


def _mounts(path: str | None) -> dict[int, float]:
    if not path:
        return {}
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
        return {int(serial): math.radians(float(deg)) for serial, deg in data.items()}
    except (OSError, yaml.YAMLError, AttributeError, TypeError, ValueError) as e:
        raise PlugworkError(f"{path}: expected a mapping 'serial: omega_deg': {e}") from None


def cmd_snapshot(args) -> int:
    sys.stdout.write(_reading(args, _catalog(args)).snapshot.to_json())
    return 0


def cmd_topology(args) -> int:
    tree = reconstruct(load_snapshot(args.snapshot))
    if args.json:
        rows = [{"position": p, "parent": q, "parent_port": k} for p, q, k in tree.edges()]
        print(json.dumps({"slaves": rows}, indent=2))
    else:
        for n in tree.nodes:
            up = "master" if n.parent == 0 else f"slave {n.parent} port {n.parent_port}"
            print(f"slave {n.position:>3}  open ports {list(n.open_ports)}  on {up}")
    return 0


def cmd_discover(args) -> int:
    from ..model import build_robot

    catalog = _catalog(args)
    reading = _reading(args, catalog)
    mounts = {**reading.mounts, **_mounts(args.mounts)}
    robot = build_robot(reading.snapshot, catalog, mounts=mounts, name=args.name)
    from ..model.mjcf import write_mjcf

    files = {
        "robot.urdf": robot.urdf,
        "robot.srdf": robot.srdf,
        "robot.mjcf.xml": write_mjcf(robot.bodies, args.name),
        "network.json": json.dumps(robot.network_json(), indent=2) + "\n",
    }
    written = write_all(Path(args.out), files)
    print(robot.summary())
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _floats(text: str, counts: tuple[int, ...], what: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in counts:
        raise PlugworkError(f"{what}: expected {' or '.join(map(str, counts))} comma-separated numbers, got {text!r}")
    return values


def cmd_sim(args) -> int:
    from ..control import PAPER_STACK, load_stack
    from ..model import build_robot
    from ..sim import ModelErrorSpec, PlantConfig
    from .simulate import plot, simulate

    catalog = _catalog(args)
    reading = _reading(args, catalog)
    robot = build_robot(reading.snapshot, catalog, mounts=reading.mounts)
    spec = load_stack(args.stack) if args.stack else PAPER_STACK
    error = ModelErrorSpec(mass=args.model_error, inertia=args.model_error, com=args.model_error * 0.1, seed=args.seed)
    config = PlantConfig(rate_hz=args.rate, friction=not args.no_friction, model_error=error, seed=args.seed)
    target = _floats(args.target, (3, 6), "--target") if args.target else None
    offset = _floats(args.offset, (3,), "--offset") if args.offset else None
    result = simulate(robot, spec, config, args.duration, target=target, offset=offset, frame=args.frame)
    if args.plot:
        plot(result, Path(args.plot))
    if args.json:
        print(json.dumps(result.figures()))
    else:
        print(f"{reading.label}: {result.summary()}")
        if args.plot:
            print(f"wrote {args.plot}")
    return 0


def cmd_demo(args) -> int:
    from .demo import Progress, run_demo

    out = Path(args.out)
    report = run_demo(_catalog(args), out, quick=args.quick, drawing=args.drawing, progress=Progress(enabled=not args.json))
    if args.json:
        print(json.dumps(report.to_json()))
    else:
        print(report.table())
        print(f"model error of the plant: {report.model_error}")
        print(f"wrote {out / 'report.json'}, plots {', '.join(str(out / r.plot) for r in report.runs)}, "
              f"models {', '.join(report.folders)}")
    return 0


def cmd_examples(args) -> int:
    print("\n".join(example_names()))
    return 0


def cmd_catalog(args) -> int:
    catalog = _catalog(args)
    for code, d in sorted(catalog.by_code.items(), key=lambda kv: kv[1].name):
        print(f"{d.name:<18} 0x{code:08X}  {d.kind:<8} {d.summary}  [{catalog.sources[code]}]")
    return 0


def cmd_bench(args) -> int:
    from ..bench import BENCHMARKS

    figures = BENCHMARKS[args.name](args)
    if args.json:
        print(json.dumps({k: v for k, (v, _) in figures.items()}))
    else:
        for key, (value, unit) in figures.items():
            print(f"{key}: {value:.6g} {unit}")
    return 0


def _bus_source(p: argparse.ArgumentParser, required: bool = True) -> argparse._MutuallyExclusiveGroup:
    g = p.add_mutually_exclusive_group(required=required)
    g.add_argument("--bus", help="bus to read: virtual:ASSEMBLY.yaml")
    g.add_argument("--example", choices=example_names(), metavar="NAME", help="a shipped example assembly")
    return g


def parser() -> argparse.ArgumentParser:
    from ..bench import BENCHMARKS

    top = argparse.ArgumentParser(prog="plugwork", description="Plug-and-work modular robots without ROS.")
    top.add_argument("--catalog", action="append", metavar="DIR", help="catalog folder layered over the default (repeatable)")
    sub = top.add_subparsers(dest="command", required=True)

    p = sub.add_parser("snapshot", help="print the bus snapshot (JSON)")
    _bus_source(p)
    p.set_defaults(func=cmd_snapshot)

    p = sub.add_parser("topology", help="rebuild parent and parent port of every slave from a snapshot")
    p.add_argument("snapshot")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_topology)

    p = sub.add_parser("discover", help="write robot.urdf, robot.srdf and network.json for what is on the bus")
    g = _bus_source(p)
    g.add_argument("--snapshot", help="a saved bus snapshot (JSON)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--mounts", help="YAML mapping of unit serial to mount rotation omega in degrees")
    p.add_argument("--name", default="plugwork", help="robot name in the URDF/SRDF")
    p.set_defaults(func=cmd_discover)

    p = sub.add_parser("sim", help="closed-loop simulation: the stack of tasks on the MuJoCo plant")
    g = _bus_source(p)
    g.add_argument("--snapshot", help="a saved bus snapshot (JSON)")
    p.add_argument("--stack", help="stack spec YAML (default: the paper's)")
    move = p.add_mutually_exclusive_group(required=True)
    move.add_argument("--target", help="x,y,z[,roll,pitch,yaw] of the frame in the base frame (m, rad)")
    move.add_argument("--offset", help="dx,dy,dz from the frame's position at the home pose (m)")
    p.add_argument("--frame", help="task frame to move (default: the first, ee_A)")
    p.add_argument("--duration", type=float, default=3.0, help="seconds of simulated time")
    p.add_argument("--rate", type=float, default=1000.0, help="control and plant rate (Hz)")
    p.add_argument("--model-error", type=float, default=0.0, help="relative error of the plant's masses and inertias")
    p.add_argument("--no-friction", action="store_true", help="plant without joint friction")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--plot", help="write reference vs actual per axis to this PNG")
    p.add_argument("--json", action="store_true", help="print one JSON object of figures")
    p.set_defaults(func=cmd_sim)

    p = sub.add_parser("demo", help="the paper's experiment in simulation: draw, get refused, plug a joint, draw")
    p.add_argument("--out", default="plugwork-demo", help="output folder (models, plots, report.json)")
    p.add_argument("--quick", action="store_true", help="a shorter drawing on half-size sheets (for CI)")
    p.add_argument("--drawing", help="a built-in drawing name or an SVG file")
    p.add_argument("--json", action="store_true", help="print the report as JSON instead of the table")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("examples", help="list the shipped example assemblies")
    p.set_defaults(func=cmd_examples)

    p = sub.add_parser("catalog", help="list the modules of the catalog")
    p.set_defaults(func=cmd_catalog)

    p = sub.add_parser("bench", help="run a benchmark and print its figures")
    p.add_argument("name", choices=sorted(BENCHMARKS))
    p.add_argument("--json", action="store_true", help="one JSON object instead of key: value lines")
    p.add_argument("--repeat", type=int, default=0, help="repetitions (0: the benchmark's default)")
    p.set_defaults(func=cmd_bench)
    return top


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except PlugworkError as e:
        print(f"plugwork: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
