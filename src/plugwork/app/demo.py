"""`plugwork demo`: the paper's experiment, replayed in simulation.

Build the 4-DOF pen arm on the virtual bus -> automatic discovery -> teach sheet 1 by hand
and draw on it -> try sheet 2, farther away: refused before anything moves -> plug in one
more joint module -> automatic rediscovery and reshape, no user input -> draw on sheet 2.
Then the part the paper leaves to future work: identify every module on the 5-DOF arm (its
parameters go to the module store, by serial), draw sheet 2 again, take the extra module
out, and draw sheet 1 again with the 4-DOF arm, whose units bring their parameters along.
The plant runs with a stated, seeded model error, so that the errors are honest.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..catalog import Catalog
from ..control import PAPER_STACK
from ..control.controller import warm_up
from ..documents import ensure_folder, write_all
from ..drawing import (PAPER_SHEETS, DrawPlugin, Sheet, TeachPlugin, Unreachable, check_reach, fit, guide, load_drawing,
                       plan_drawing)
from ..errors import PlugworkError
from ..examples import load_example
from ..identify import ExcitePlugin, identify_running
from ..runtime import ControllerPlugin, HistoryPlugin, Reconfiguration, Runtime
from ..sim import ModelErrorSpec, PlantConfig
from .demo_world import EmulatedWorld, RigWorld
from ..record import recording
from ..store import ModuleStore

#: the plant's bodies differ from the catalog by this much (seeded, per unit): masses and
#: inertias ±5 %, centres of mass ±2 mm per axis, joint friction ±20 % (on, and compensated
#: only once identified)
MODEL_ERROR = ModelErrorSpec(mass=0.05, inertia=0.05, com=0.002, friction=0.2, seed=7)
IDENTIFY_S, QUICK_IDENTIFY_S = 20.0, 10.0  # excitation length (simulated seconds)
SHEET_1, SHEET_2 = PAPER_SHEETS["sheet 1"], PAPER_SHEETS["sheet 2"]
LIFT_AFTER_TEACHING = 0.03  # m above the sheet, where the person lets go of the pen
NEW_JOINT = ("extra", "joint_elbow_m", "fore_link", "output")  # label, module, parent, connector (+ _cia402 over SOEM)
World = RigWorld | EmulatedWorld


@dataclass
class DrawingRun:
    """One drawing of the demo: its configuration, timings and errors."""

    config: str
    dof: int
    discovery_ms: float
    model_ms: float
    reshape_ms: float
    max_xy_error_mm: float = float("nan")
    rms_xy_error_mm: float = float("nan")
    plot: str = ""
    identified: bool = False  # the model uses the units' identified parameters
    reference_xy: np.ndarray = field(default=None, repr=False)
    actual_xy: np.ndarray = field(default=None, repr=False)


@dataclass
class DemoReport:
    """The demo's runs, refusal and identification (report.json)."""

    runs: list[DrawingRun]
    refusals: list[dict]
    model_error: dict
    folders: list[str]
    identification: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)  # the simulated world: its profile and the keys set for every module
    teaching: dict = field(default_factory=dict)  # how far each recorded point was from where the hand held the pen
    recording: dict | None = None  # the run's MCAP file and what it holds (None: not recorded)

    def table(self) -> str:
        """The runs as the table the demo prints."""
        head = (f"{'configuration':<26}{'model':>11}{'DOF':>4}{'discovery ms':>14}{'model ms':>10}{'reshape ms':>12}"
                f"{'max xy mm':>11}{'RMS xy mm':>11}")
        rows = [head, "-" * len(head)]
        for r in self.runs:
            rows.append(
                f"{r.config:<26}{'identified' if r.identified else 'catalog':>11}{r.dof:>4}{r.discovery_ms:>14.2f}"
                f"{r.model_ms:>10.2f}{r.reshape_ms:>12.2f}{r.max_xy_error_mm:>11.2f}{r.rms_xy_error_mm:>11.2f}"
            )
        for f in self.refusals:
            rows.append(f"refused: {f['config']} on {f['sheet']}: {f['reason']}")
        return "\n".join(rows)

    def to_json(self) -> dict:
        """report.json's content."""
        keys = ("config", "identified", "dof", "discovery_ms", "model_ms", "reshape_ms", "max_xy_error_mm",
                "rms_xy_error_mm", "plot")
        return {
            "runs": [{k: getattr(r, k) for k in keys} for r in self.runs],
            "refusals": self.refusals,
            "model_error": self.model_error,
            "identification": self.identification,
            "plant": self.plant,
            "teaching": self.teaching,
            "models": self.folders,
            "recording": self.recording,
        }


class Progress:
    """One line per phase, and a percentage while drawing (on a terminal)."""

    def __init__(self, stream=sys.stderr, enabled: bool = True) -> None:
        self.stream, self.enabled = stream, enabled
        self.tty = enabled and stream.isatty()

    def phase(self, text: str) -> None:
        """Say which phase starts."""
        if self.enabled:
            self.stream.write(f"[plugwork demo] {text}\n")
            self.stream.flush()

    def fraction(self, label: str, x: float) -> None:
        """Say how far a long phase is."""
        if self.tty:
            self.stream.write(f"\r  {label} {100 * x:5.1f} %")
            if x >= 1:
                self.stream.write("\n")
            self.stream.flush()


def _wait(rt: Runtime, condition: Callable[[], bool], limit: float, what: str, progress: Progress | None = None,
          total: float | None = None) -> None:
    start = rt.time
    while not condition():
        if rt.time - start > limit:
            raise PlugworkError(f"demo: {what} did not finish within {limit:.0f} s of simulated time")
        rt.cycle()
        if progress is not None and total and rt.stats.cycles % 500 == 0:
            progress.fraction(what, min(1.0, (rt.time - start) / total))
    if progress is not None and total:
        progress.fraction(what, 1.0)


def _teach(rt: Runtime, world: World, teach: TeachPlugin, corners, errors: list[float]) -> Sheet:
    """A person guides the tip to each corner and presses 'record'; the teach plugin sees
    only the measured joints, so the sheet is where the hand really brought the pen (each
    recorded point's distance from the pen's true tip goes into `errors`, m)."""
    teach.begin(rt)
    teach.clear()
    for corner in corners:
        guide(rt, world.hand, teach, corner)
        recorded = teach.record(rt)
        errors.append(float(np.linalg.norm(recorded - world.tip(teach.frame))))
    sheet = teach.sheet()
    # and lifts the pen (held upright all along) off the middle of the sheet before letting go
    guide(rt, world.hand, teach, sheet.to_base(np.array([[sheet.width / 2, sheet.height / 2]]), LIFT_AFTER_TEACHING)[0])
    teach.end(rt)
    rt.run(0.3)
    return sheet


def _draw(rt: Runtime, draw: DrawPlugin, sheet: Sheet, strokes, progress: Progress, label: str):
    """Plan, check reachability (raises Unreachable before anything moves), then draw."""
    dyn = rt.robot.dynamics
    start = dyn.frame_pose(dyn.frame_id(draw.frame), rt.api.q)
    timeline = plan_drawing(sheet, fit(strokes, sheet), start, rt.period)
    check_reach(rt.robot, draw.frame, timeline, rt.api.q, sheet)
    draw.begin(rt, timeline)
    _wait(rt, lambda: not draw.active, timeline.duration + 5.0, label, progress, timeline.duration)
    if draw.aborted:
        raise PlugworkError(f"demo: drawing aborted: {draw.aborted}")
    mask = timeline.pen_down & ~np.isnan(draw.actual[:, 0])
    ref = np.where(mask[:, None], sheet.to_sheet(timeline.position), np.nan)  # NaN: pen up, a gap in the plot
    act = np.where(mask[:, None], sheet.to_sheet(np.nan_to_num(draw.actual)), np.nan)
    err = np.linalg.norm(act[mask] - ref[mask], axis=1)
    return ref, act, float(err.max() * 1e3), float(np.sqrt(np.mean(err**2)) * 1e3)


def _run(config: str, rt: Runtime, rec, sheet: Sheet, draw: DrawPlugin, strokes, progress: Progress, label: str,
         identified: bool) -> DrawingRun:
    ref, act, emax, erms = _draw(rt, draw, sheet, strokes, progress, label)
    return DrawingRun(config, rt.robot.dof, rec.phases_ms["read"] + rec.phases_ms["discover"], rec.phases_ms["model"],
                      rec.phases_ms["reshape"], emax, erms, "", identified, ref, act)


def _reconfigured(rt: Runtime, what: str) -> Reconfiguration:
    """Run until the runtime has rebuilt the model and resumed (nobody tells it to)."""
    n_before = len(rt.reconfigurations)
    _wait(rt, lambda: len(rt.reconfigurations) > n_before and not rt.holding, 5.0, what)
    rec = rt.reconfigurations[-1]
    if not rec.ok:
        raise PlugworkError(f"demo: {what} failed: {rec.reason}")
    return rec


def run_demo(catalog: Catalog, out: Path, *, quick: bool = False, drawing: str | None = None,
             model_error: ModelErrorSpec = MODEL_ERROR, progress: Progress | None = None,
             identify_s: float | None = None, plant: PlantConfig = PlantConfig(),
             record: Path | None = None, over_soem: bool = False) -> DemoReport:
    """`plant`: the simulated world (its model error is `model_error`'s); `record`: the run
    as an MCAP file (None: not recorded); `over_soem`: the arm with CiA 402 drives behind a
    real master and the ESC emulator (root), instead of the virtual bus."""
    plant = plant.model_copy(update={"model_error": model_error})
    arm4 = load_example("arm4_cia402" if over_soem else "arm4_pen")
    world = (EmulatedWorld if over_soem else RigWorld)(arm4, catalog, plant)
    try:
        return _run_demo(world, arm4, catalog, out, quick, drawing, model_error, progress, identify_s, plant, record,
                         "_cia402" if over_soem else "")
    finally:
        world.close()


def _run_demo(world: World, arm4, catalog, out, quick, drawing, model_error, progress, identify_s, plant, record,
              variant: str) -> DemoReport:
    identify_s = identify_s or (QUICK_IDENTIFY_S if quick else IDENTIFY_S)
    progress = progress or Progress(enabled=False)
    strokes = load_drawing(drawing or ("square" if quick else "star_in_circle"))
    if quick:
        strokes = [0.5 * s for s in strokes]  # fit() rescales; the half-size sheet below keeps it small
    ensure_folder(out)
    store_path = out / "modules.sqlite"
    for leftover in out.glob("modules.sqlite*"):  # every demo starts from modules nobody identified
        leftover.unlink()
    store = ModuleStore(store_path)
    warm_up()  # load the compiled controller once, so that no phase below is timed with it

    label, module, parent, connector = NEW_JOINT
    module += variant
    progress.phase(f"bolting together the 4-DOF pen arm on {world.where}")
    control = ControllerPlugin(PAPER_STACK)
    teach = TeachPlugin(control)
    draw = DrawPlugin(control)
    excite_plugin = ExcitePlugin(control)
    recorder = recording(record, draw=draw)
    rt = Runtime(world.backend, catalog, [teach, draw, control, excite_plugin, HistoryPlugin(store), *filter(None, [recorder])],
                 out=out / "models", name="plugwork", store=store)
    rt.start()
    first = rt.reconfigurations[0]
    progress.phase(f"discovered {rt.robot.dof} DOF: {_phases(first)} -> {first.folder}")

    corner, w, h = SHEET_1
    if quick:
        w, h = w / 2, h / 2
    c = np.asarray(corner)
    progress.phase("teaching sheet 1 by hand (gravity compensation only)")
    taught: list[float] = []
    sheet1 = _teach(rt, world, teach, [c, c + [w, 0, 0], c + [0, h, 0]], taught)
    progress.phase("drawing on sheet 1")
    runs = [_run("4-DOF arm, sheet 1", rt, first, sheet1, draw, strokes, progress, "sheet 1", False)]

    corner2, w2, h2 = SHEET_2
    if quick:  # half size, same far edge
        corner2 = [corner2[0] + w2 / 2, corner2[1] + h2 / 2, corner2[2]]
        w2, h2 = w2 / 2, h2 / 2
    c2 = np.asarray(corner2)
    corners2 = [c2, c2 + [w2, 0, 0], c2 + [0, h2, 0]]
    sheet2 = Sheet.from_points(*corners2)  # where the 4-DOF arm is asked to draw: its hand cannot teach there
    refusals = []
    q_before = rt.api.q.copy()
    progress.phase("trying sheet 2, farther away")
    try:
        _draw(rt, draw, sheet2, strokes, progress, "sheet 2")
        raise PlugworkError("demo: the 4-DOF arm was expected to be refused on sheet 2")
    except Unreachable as e:
        moved = float(np.abs(rt.api.q - q_before).max())
        refusals.append({"config": "4-DOF arm", "sheet": "sheet 2", "reason": str(e), "joint_motion_rad": moved})
        progress.phase(f"refused: {e}")

    progress.phase(f"plugging in one more joint module ({module}) between {parent} and the wrist")
    world.insert(label, module, parent, connector)
    second = _reconfigured(rt, "rediscovery")
    progress.phase(f"rediscovered {rt.robot.dof} DOF and reshaped: {_phases(second)} -> {second.folder}")
    rt.run(0.5)
    progress.phase("teaching sheet 2 by hand (the 5-DOF arm reaches it)")
    sheet2 = _teach(rt, world, teach, corners2, taught)
    progress.phase("drawing on sheet 2")
    runs.append(_run("5-DOF arm, sheet 2", rt, second, sheet2, draw, strokes, progress, "sheet 2", False))

    progress.phase(f"identifying every module of the 5-DOF arm ({identify_s:.0f} s excitation about its home pose)")
    result = identify_running(rt, excite_plugin, identify_s, progress=lambda x: progress.fraction("excitation", x),
                              note=progress.phase)
    store.identified(second.folder.name if second.folder else "v002", "full", result.units.values(), result.summary())
    rt.remodel(f"identified parameters of {len(result.units)} units")
    third = _reconfigured(rt, "remodelling with the identified parameters")
    progress.phase(f"residual torque RMS on held-out data {_rms(result.rms_before)} -> {_rms(result.rms_after)} N m; "
                   f"{third.folder} uses {len(rt.robot.identified)} identified units")

    progress.phase("taking the extra joint module out again: the 4-DOF arm's units bring what was identified")
    world.reassemble(arm4)
    fourth = _reconfigured(rt, "rediscovery")
    if set(rt.robot.identified) != {j.serial for j in rt.robot.joints} | set(rt.robot.identified):
        raise PlugworkError("demo: the 4-DOF model does not use every joint's identified parameters")
    rt.run(0.5)
    progress.phase("drawing on sheet 1 again (identified parameters)")
    runs.append(_run("4-DOF arm, sheet 1", rt, fourth, sheet1, draw, strokes, progress, "sheet 1", True))

    progress.phase("plugging the extra joint module in again")
    world.insert(label, module, parent, connector)
    fifth = _reconfigured(rt, "rediscovery")
    rt.run(0.5)
    progress.phase("drawing on sheet 2 again (identified parameters)")
    runs.append(_run("5-DOF arm, sheet 2", rt, fifth, sheet2, draw, strokes, progress, "sheet 2", True))
    rt.stop()

    for sheet, name, pair in ((sheet1, "arm4_sheet1.png", (runs[0], runs[2])), (sheet2, "arm5_sheet2.png", (runs[1], runs[3]))):
        for r in pair:
            r.plot = name
        _plot(pair, sheet, out / name)
    report = DemoReport(runs, refusals, {**model_error.model_dump(), "friction_on": True, "drive_loop": plant.drive_loop},
                        [str(x.folder) for x in rt.reconfigurations if x.folder],
                        {"store": store_path.name, "excitation_s": identify_s, **result.report()},
                        {"profile": plant.profile, "overrides": plant.overrides, "drive_loop": plant.drive_loop},
                        {"points": len(taught), "max_error_mm": 1e3 * max(taught), "mean_error_mm": 1e3 * float(np.mean(taught))},
                        recorder.summary.to_json() if recorder is not None else None)
    write_all(out, {"report.json": json.dumps(report.to_json(), indent=2) + "\n"})
    return report


def _phases(rec: Reconfiguration) -> str:
    """A reconfiguration's phases as the table counts them (discovery = bus read + topology)."""
    ms = rec.phases_ms
    files = f", {ms['write']:.1f} ms of it writing the model files" if rec.dof_before == 0 and "write" in ms else ""
    return (f"discovery {ms['read'] + ms['discover']:.2f} ms, model {ms['model']:.2f} ms, reshape {ms['reshape']:.2f} ms "
            f"({ms['total']:.1f} ms in all{files})")


def _rms(values) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in values) + "]"


def _plot(runs: tuple[DrawingRun, ...], sheet: Sheet, path: Path) -> None:
    """One sheet's drawings (the catalog's model and the identified one): the reference and
    each pen trace on the sheet, and each run's x-y error over time (the paper's Fig. 11)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=(12.0, 5.6), gridspec_kw={"width_ratios": [1.0, 1.25]})
    ref = runs[0].reference_xy * 1e3
    ax.plot(ref[:, 0], ref[:, 1], "--", color="0.35", lw=1.2, label="reference")
    for r, color in zip(runs, ("tab:orange", "tab:blue")):
        what = "identified model" if r.identified else "catalog model"
        label = f"{what}: max {r.max_xy_error_mm:.2f} mm, RMS {r.rms_xy_error_mm:.2f} mm"
        ax.plot(r.actual_xy[:, 0] * 1e3, r.actual_xy[:, 1] * 1e3, lw=1.0, color=color, label=label)
        err = np.linalg.norm(r.actual_xy - r.reference_xy, axis=1) * 1e3  # NaN while the pen is up: a gap
        t = (np.arange(len(err)) - np.flatnonzero(~np.isnan(err))[0]) * 1e-3  # 1 kHz, from the pen's first touch
        ax_err.plot(t, err, lw=0.9, color=color, label=what)
    ax.set_xlim(0, sheet.width * 1e3)
    ax.set_ylim(0, sheet.height * 1e3)
    ax.set_aspect("equal")
    ax.set_xlabel("x on the sheet [mm]")
    ax.set_ylabel("y on the sheet [mm]")
    ax.set_title(f"{runs[0].config}: reference and pen traces")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, ncol=1, frameon=False)
    ax_err.set_xlabel("time since the pen first touched the sheet [s] (gaps: pen up)")
    ax_err.set_ylabel("x-y error [mm]")
    ax_err.set_title("x-y error over time (distance from the reference in the sheet's plane)")
    ax_err.set_ylim(bottom=0)
    ax_err.set_xlim(left=0)
    ax_err.grid(alpha=0.3)
    ax_err.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
