"""`plugwork bench faults`: the fault campaign, through SOEM and the emulator on a veth pair
in a throw-away namespace (needs root). Each case reports the robot's state at the end
(held / recovered), whether every model version is still whole, and its figures.

The robot runs as `plugwork serve` runs it: a 1 kHz loop paced to the wall clock, the bus
polled and the model rebuilt in a worker, the MuJoCo twin behind the emulated drives.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import yaml

from ..app.netns import EMULATOR_RET_US, emulated_link, skip_reason
from ..assembly import Assembly, changed
from ..bus.backends import read_assembly
from ..bus.master.soem import SoemBackend, SoemError, frame_patience, read_soem
from ..bus.master.drive import cia402_expectation
from ..catalog import Catalog, LiveCatalog, load_catalog
from ..control import PAPER_STACK
from ..errors import PlugworkError
from ..examples import load_example
from ..model.versions import check_version
from ..runtime import ControllerPlugin, Runtime
from ..runtime.priority import realtime_thread
from ..topology import reconstruct

#: the emulator is Python and steps MuJoCo per frame: it needs more than a real ESC
CYCLE_TIMEOUT_US = 20_000
Figures = dict[str, tuple[object, str]]


def _say(text: str) -> None:
    print(f"[bench faults] {text}", file=sys.stderr, flush=True)


class Robot:
    """The emulated robot and the runtime over it, the loop in its own real-time thread;
    `do` runs a function between two cycles and waits for its result."""

    def __init__(self, link, catalog: Catalog | LiveCatalog, out: Path) -> None:
        self.link = link
        self.backend = SoemBackend(link.iface, cycle_timeout_us=CYCLE_TIMEOUT_US, expect=cia402_expectation(catalog))
        self.rt = Runtime(self.backend, catalog, [ControllerPlugin(PAPER_STACK)], realtime=True, out=out)
        self._jobs: list = []
        self._stop = False
        self.failure: BaseException | None = None
        started = threading.Event()
        self._thread = threading.Thread(target=self._loop, args=(started,), daemon=True)
        self._thread.start()
        started.wait(60)
        if self.failure is not None:
            raise PlugworkError(f"the robot did not start: {self.failure}")

    def _loop(self, started) -> None:
        realtime_thread()
        try:
            self.rt.start()
            started.set()
            while not self._stop:
                self.rt.cycle()
                while self._jobs:
                    fn, box, done = self._jobs.pop(0)
                    box.append(fn())
                    done.set()
        except BaseException as e:  # a defect: the case reports it instead of waiting forever
            self.failure = e
            started.set()

    def do(self, fn):
        """Run `fn` in the loop thread between two cycles."""
        box, done = [], threading.Event()
        self._jobs.append((fn, box, done))
        while not done.wait(0.1):
            if self.failure is not None or not self._thread.is_alive():
                raise PlugworkError(f"the loop stopped: {type(self.failure).__name__}: {self.failure}")
        return box[0]

    def send(self, command: str) -> str:
        """A command to the emulator."""
        reply = self.link.send(command)
        if reply.startswith("error"):
            raise PlugworkError(f"emulator: {command}: {reply}")
        return reply

    def motion(self) -> dict:
        """How far the emulated robot moved since its mark."""
        return json.loads(self.send("motion"))

    def until(self, done, limit_s: float = 10.0) -> float:
        """Seconds until `done(rt)` holds (checked between two cycles)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < limit_s:
            if self.do(lambda: done(self.rt)):
                return time.monotonic() - t0
            time.sleep(0.002)
        raise PlugworkError(f"the robot did not settle within {limit_s:g} s (holding: {self.rt.hold_reason})")

    def close(self) -> None:
        """Stop the loop and the runtime."""
        self._stop = True
        self._thread.join(10)
        self.rt.stop()
        self.backend.close()


@contextmanager
def _robot(example: str, catalog: Catalog | LiveCatalog, *, rig_catalog: tuple[str, ...] = (), lockstep: bool = False):
    """The emulated arm and its twin; in `lockstep` the twin waits for a late master (tests on
    a busy machine), else it runs on the wall clock, as hardware does."""
    with tempfile.TemporaryDirectory() as tmp, frame_patience(EMULATOR_RET_US), \
            emulated_link("--example", example, "--plant", "mujoco", *(["--lockstep"] if lockstep else []),
                          catalog=rig_catalog) as link:
        robot = Robot(link, catalog, Path(tmp) / "models")
        try:
            robot.out = Path(tmp)
            yield robot
        finally:
            robot.close()


def _files(robot: Robot, catalog: Catalog) -> str:
    """'whole' when every model version written during the case loads and is its own."""
    robot.rt.files_written(timeout=60)  # the writer thread shares the cores with the loop (and, in CI, more)
    out = robot.rt.out
    for folder in sorted(p for p in out.iterdir() if p.name.startswith("v")):
        try:
            check_version(folder, catalog)
        except PlugworkError as e:
            return f"BROKEN: {e}"
    return "whole"


def _state(rt: Runtime, dof: int) -> str:
    if rt.holding:
        return "held"
    return "recovered" if rt.robot.dof == dof else f"running with {rt.robot.dof} DOF, expected {dof}"


def _settled(dof: int):
    return lambda rt: rt.robot.dof == dof and not rt.holding and bool(getattr(rt.backend.read(), "fresh", True))


def _change(robot: Robot, command: str, dof: int, limit_s: float = 10.0) -> float:
    """Make a change on the rig; seconds from the change (the emulator's reply: building the
    changed rig takes it a while, a person bolting a module on does not) until the runtime
    has modelled it and runs again."""
    n = len(robot.rt.reconfigurations)
    robot.send(command)
    return robot.until(lambda rt: len(rt.reconfigurations) > n and _settled(dof)(rt), limit_s)


def _yaml(folder: Path, assembly: Assembly) -> Path:
    path = folder / f"{assembly.name}.yaml"
    path.write_text(yaml.safe_dump(assembly.model_dump(mode="json")))
    return path


#: the arms the campaign runs on (`--example`): plugwork's own process data, or CiA 402 drives
ARMS = ("arm4_pen", "arm4_cia402")


def _elbow(arm: str) -> str:
    """The module the arm's elbow is (what a hot-plug inserts: one more of it)."""
    return next(m.module for m in load_example(arm).modules if m.name == "elbow")


# the cases ------------------------------------------------------------------------------------
def case_loss(catalog: Catalog, arm: str, scans: int = 20) -> Figures:
    """Frame loss at several rates: every scan right or refused, and how long it took (on the
    7-DOF arm, whichever arm the campaign runs on: discovery reads the SII, not the drives)."""
    example = "arm7_gripper"
    truth = read_assembly(load_example(example), catalog).snapshot
    out: Figures = {}
    with emulated_link("--example", example, "--seed", "7") as link:
        for loss in (0.01, 0.05, 0.10, 0.20):
            link.send(f"drop {loss}")
            times, right, wrong, errors = [], 0, 0, 0
            for _ in range(scans):
                t0 = time.perf_counter()
                try:
                    snapshot = read_soem(link.iface, scan_timeout=10.0)
                except SoemError:
                    errors += 1
                    continue
                finally:
                    times.append(time.perf_counter() - t0)
                if snapshot == truth and reconstruct(snapshot).edges() == reconstruct(truth).edges():
                    right += 1
                else:
                    wrong += 1
            key = f"loss{round(loss * 100)}"
            out[f"{key}_right"] = (f"{right}/{scans}", "scans")
            out[f"{key}_wrong"] = (wrong, "scans (must be 0)")
            out[f"{key}_median_s"] = (statistics.median(times), "s to a believed snapshot")
            out[f"{key}_max_s"] = (max(times), "s")
            _say(f"{loss:.0%} frame loss: {right}/{scans} right, {errors} clear errors, median {statistics.median(times):.2f} s")
    return out


def case_hotplug(catalog: Catalog, arm: str, *, lockstep: bool = False) -> Figures:
    """A module inserted and unplugged through SOEM while the robot holds its pose."""
    out: Figures = {}
    with _robot(arm, catalog, lockstep=lockstep) as robot:
        robot.until(_settled(4))
        # an insertion in the middle of the arm, then the wrist and its pen unplugged
        inserted = f"insert extra {_elbow(arm)} fore_link output"
        for name, command, dof in (("insert", inserted, 5), ("unplug", "unplug wrist", 4)):
            robot.send("mark")
            took = _change(robot, command, dof)
            m = robot.motion()
            out[f"hotplug_{name}_joint_mrad"] = (m["joint_mrad"], "mrad (target <= 2)")
            out[f"hotplug_{name}_tip_mm"] = (m["tip_mm"], "mm (target <= 1)")
            out[f"hotplug_{name}_s"] = (took, "s from the change to the reshaped robot")
            out[f"hotplug_{name}_state"] = (_state(robot.rt, dof), "")
            phases = robot.rt.reconfigurations[-1].phases_ms
            out[f"hotplug_{name}_reenumerate_ms"] = (phases["read"], "ms, the bus read again (probe + SOEM)")
            _say(f"hot-plug {name}: {m['joint_mrad']:.2f} mrad, {m['tip_mm']:.2f} mm, {took:.2f} s (most: {m['worst']})")
        out["hotplug_files"] = (_files(robot, catalog), "")
    return out


def case_cable(catalog: Catalog, arm: str, *, lockstep: bool = False) -> Figures:
    """A cable pulled, then put back."""
    out: Figures = {}
    assembly = load_example(arm)
    with _robot(arm, catalog, lockstep=lockstep) as robot:
        whole = _yaml(robot.out, assembly)
        robot.until(_settled(4))
        robot.send("mark")
        _change(robot, "unplug elbow", 2)  # the cable at the upper link's output: elbow, forearm, wrist, pen gone
        m = robot.motion()
        out["cable_pull_joint_mrad"] = (m["joint_mrad"], "mrad, the joints that remain (target <= 2)")
        out["cable_pull_message"] = (robot.rt.reconfigurations[-1].change, "")
        out["cable_pull_state"] = ("held, then running on 2 DOF" if robot.rt.robot.dof == 2 else _state(robot.rt, 2), "")
        robot.send("mark")
        took = _change(robot, f"reassemble {whole}", 4)
        out["cable_back_recovery_s"] = (took, "s to the full robot (target <= 1)")
        out["cable_back_state"] = (_state(robot.rt, 4), "")
        out["cable_files"] = (_files(robot, catalog), "")
        _say(f"cable pull: {m['joint_mrad']:.2f} mrad ({out['cable_pull_message'][0]}); put back: {took:.2f} s")
    return out


def case_power_and_stuck(catalog: Catalog, arm: str, *, lockstep: bool = False) -> Figures:
    """A module power-cycled; a slave stuck below OP."""
    out: Figures = {}
    with _robot(arm, catalog, lockstep=lockstep) as robot:
        robot.until(_settled(4))
        versions = robot.rt.version
        robot.send("mark")
        stale0 = robot.rt.stats.stale
        robot.send("power-cycle elbow")
        took = robot.until(lambda rt: _settled(4)(rt) and robot.motion()["holding"] == [])
        out["power_cycle_recovery_s"] = (took, "s")
        out["power_cycle_joint_mrad"] = (robot.motion()["joint_mrad"], "mrad")
        out["power_cycle_stale_cycles"] = (robot.rt.stats.stale - stale0, "cycles held for, no torque from their data")
        out["power_cycle_state"] = (_state(robot.rt, 4) + ("" if robot.rt.version == versions else ", remodelled"), "")
        # a slave that will not go to OP again (its ESC refuses, AL status 0x001B)
        robot.send("stuck 5")
        robot.send("mark")
        robot.send("power-cycle elbow")
        robot.until(lambda rt: rt.holding and "did not reach OP" in rt.hold_reason)
        message = robot.rt.hold_reason  # as it was when the fault was seen
        time.sleep(1.0)
        m = robot.motion()
        out["stuck_state"] = ("held", "")
        out["stuck_message"] = (message, "")
        out["stuck_held_joint_mrad"] = (m["joint_mrad"], "mrad over 1 s held")
        robot.send("unstuck 5")
        took = robot.until(_settled(4), limit_s=20)
        out["stuck_recovery_s"] = (took, "s after the slave goes to OP again")
        out["stuck_after_state"] = (_state(robot.rt, 4), "")
        out["power_files"] = (_files(robot, catalog), "")
        _say(f"power cycle: back in {out['power_cycle_recovery_s'][0]:.2f} s; stuck slave: held, back in {took:.2f} s")
    return out


def case_frames(catalog: Catalog, arm: str, *, lockstep: bool = False) -> Figures:
    """Wrong working counters and late frames."""
    out: Figures = {}
    with _robot(arm, catalog, lockstep=lockstep) as robot:
        robot.until(_settled(4))
        for name, command in (("bad_wkc_2", "bad-wkc 0.02"), ("late_2", "delay 0.02")):
            robot.send("mark")
            stale0, cycles0 = robot.rt.stats.stale, robot.rt.stats.cycles
            robot.send(command)
            time.sleep(2.0)
            robot.send(command.split()[0] + " 0")
            m = robot.motion()
            stale, cycles = robot.rt.stats.stale - stale0, robot.rt.stats.cycles - cycles0
            periods = list(robot.rt.stats.period_s)[-cycles:]
            missed = sum(p > 1.5 * robot.rt.period for p in periods)
            out[f"{name}_stale_cycles"] = (stale, f"of {cycles} cycles held for (their data not used)")
            out[f"{name}_missed_cycles"] = (missed, "cycles started over half a period late")
            out[f"{name}_joint_mrad"] = (m["joint_mrad"], "mrad over 2 s")
            out[f"{name}_state"] = (_state(robot.rt, 4), "")
            _say(f"{name}: {stale} of {cycles} cycles held, {m['joint_mrad']:.2f} mrad")
        out["frames_files"] = (_files(robot, catalog), "")
    return out


def case_changes(catalog: Catalog, arm: str, *, lockstep: bool = False) -> Figures:
    """Two changes within one poll, and a change while the bus is being read again."""
    out: Figures = {}
    assembly = load_example(arm)
    side = ("plug", "side", "joint_straight_m", "base", "branch_2")
    extra = ("insert", "extra", _elbow(arm), "fore_link", "output")
    both = changed(changed(assembly, *side), *extra)
    with _robot(arm, catalog, lockstep=lockstep) as robot:
        robot.until(_settled(4))
        robot.send(" ".join(side))
        _change(robot, " ".join(extra), 6)
        out["two_changes_model_matches_bus"] = (_matches(robot, both, catalog), "")
        # a change while the bus is being read again after the one before
        back = _yaml(robot.out, assembly)
        robot.send(f"reassemble {back}")
        robot.until(lambda rt: rt.holding)
        _change(robot, " ".join(side), 5)
        out["change_during_rediscovery_model_matches_bus"] = (_matches(robot, changed(assembly, *side), catalog), "")
        out["changes_files"] = (_files(robot, catalog), "")
        _say(f"two changes in one poll: {out['two_changes_model_matches_bus'][0]}; "
             f"a change during rediscovery: {out['change_during_rediscovery_model_matches_bus'][0]}")
    return out


def _matches(robot: Robot, assembly: Assembly, catalog: Catalog) -> str:
    robot.rt.files_written()
    current = (robot.rt.out / "current" / "snapshot.json").read_text()
    from ..bus.snapshot import BusSnapshot

    truth = read_assembly(assembly, catalog).snapshot
    return "yes" if BusSnapshot.model_validate_json(current) == truth else "NO"


def case_unknown(catalog: Catalog, arm: str, *, lockstep: bool = False) -> Figures:
    """An unknown module plugged in live; then its description put into the runtime's catalog
    folder while it runs: first one that fails validation, then a good one."""
    out: Figures = {}
    with tempfile.TemporaryDirectory() as rig_dir, tempfile.TemporaryDirectory() as live_dir:
        src = Path(__file__).resolve().parents[1] / "catalog" / "modules" / "joint_straight_m.yaml"
        desc = yaml.safe_load(src.read_text())
        desc["name"], desc["identifier"]["id"] = "mystery_joint", 9
        (Path(rig_dir) / "mystery_joint.yaml").write_text(yaml.safe_dump(desc))
        live = LiveCatalog([live_dir])
        with _robot(arm, live, rig_catalog=(rig_dir,), lockstep=lockstep) as robot:
            robot.until(_settled(4))
            before = (robot.rt.out / "current").resolve()
            robot.send("mark")
            robot.send("plug x mystery_joint base branch_2")
            robot.until(lambda rt: rt.holding and "cannot model" in rt.hold_reason)
            time.sleep(0.5)
            out["unknown_state"] = ("held", "")
            out["unknown_message"] = (robot.rt.hold_reason, "")
            out["unknown_held_joint_mrad"] = (robot.motion()["joint_mrad"], "mrad")
            out["unknown_old_model_current"] = ("yes" if (robot.rt.out / "current").resolve() == before else "NO", "")
            # its description arrives while the robot runs, first with a mistake in it
            broken = {**desc, "joint": {**desc["joint"], "gear_ratio": -5}}
            (Path(live_dir) / "mystery_joint.yaml").write_text(yaml.safe_dump(broken))
            robot.until(lambda rt: rt.holding and "gear_ratio" in rt.hold_reason)
            out["catalog_invalid_state"] = ("held", "")
            out["catalog_invalid_message"] = (robot.rt.hold_reason, "")
            out["catalog_invalid_old_model_current"] = (
                "yes" if (robot.rt.out / "current").resolve() == before else "NO", "")
            (Path(live_dir) / "mystery_joint.yaml").write_text(yaml.safe_dump(desc))
            out["catalog_fixed_recovery_s"] = (robot.until(_settled(5)), "s to the robot with the new module, no restart")
            out["unknown_files"] = (_files(robot, live.catalog), "")
            _say(f"unknown module: {out['unknown_message'][0][:90]}; a broken description: "
                 f"{out['catalog_invalid_message'][0][:90]}")
    return out


CASES = {"loss": case_loss, "hotplug": case_hotplug, "cable": case_cable, "power": case_power_and_stuck,
         "frames": case_frames, "changes": case_changes, "unknown": case_unknown}


def bench_faults(args) -> Figures:
    """`plugwork bench faults`: the fault campaign, every case or one."""
    reason = skip_reason()
    if reason:
        raise PlugworkError(f"bench faults: {reason}")
    catalog = load_catalog()
    out: Figures = {}
    chosen = CASES if not getattr(args, "case", None) else {args.case: CASES[args.case]}
    for name, case in chosen.items():
        _say(f"case {name}")
        arm = getattr(args, "example", None) or ARMS[0]
        if arm not in ARMS:
            raise PlugworkError(f"bench faults --example {arm}: one of {', '.join(ARMS)}")
        out.update(case(catalog, arm, args.repeat or 20) if name == "loss" else
                   case(catalog, arm, lockstep=getattr(args, "lockstep", False)))
    return out
