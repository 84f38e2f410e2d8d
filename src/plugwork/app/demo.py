"""`plugwork demo`: the paper's experiment, replayed in simulation.

Build the 4-DOF pen arm on the virtual bus -> automatic discovery -> teach sheet 1 by hand
and draw on it -> try sheet 2, farther away: refused before anything moves -> plug in one
more joint module -> automatic rediscovery and reshape, no user input -> draw on sheet 2.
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
from ..drawing import DrawPlugin, Sheet, TeachPlugin, Unreachable, check_reach, fit, guide, load_drawing, plan_drawing
from ..errors import PlugworkError
from ..examples import load_example
from ..runtime import ControllerPlugin, Runtime
from ..sim import ModelErrorSpec, PlantConfig
from ..sim.rig import VirtualRig

#: the plant's bodies differ from the catalog by this much (seeded): masses and inertias
#: ±5 %, centres of mass ±2 mm per axis; joint friction is on and not compensated
MODEL_ERROR = ModelErrorSpec(mass=0.05, inertia=0.05, com=0.002, seed=7)
SHEET_1 = ([0.45, -0.09, 0.10], 0.20, 0.18)  # corner (base frame, m), width, height: within the 4-DOF reach
SHEET_2 = ([0.74, -0.09, 0.10], 0.18, 0.18)  # farther: only the 5-DOF arm reaches it
NEW_JOINT = ("extra", "joint_elbow_m", "fore_link", "output")  # label, module, parent, connector


@dataclass
class DrawingRun:
    config: str
    dof: int
    discovery_ms: float
    model_ms: float
    reshape_ms: float
    max_xy_error_mm: float = float("nan")
    rms_xy_error_mm: float = float("nan")
    plot: str = ""
    reference_xy: np.ndarray = field(default=None, repr=False)
    actual_xy: np.ndarray = field(default=None, repr=False)


@dataclass
class DemoReport:
    runs: list[DrawingRun]
    refusals: list[dict]
    model_error: dict
    folders: list[str]

    def table(self) -> str:
        head = f"{'configuration':<26}{'DOF':>4}{'discovery ms':>14}{'model ms':>10}{'reshape ms':>12}{'max xy mm':>11}{'RMS xy mm':>11}"
        rows = [head, "-" * len(head)]
        for r in self.runs:
            rows.append(
                f"{r.config:<26}{r.dof:>4}{r.discovery_ms:>14.2f}{r.model_ms:>10.2f}{r.reshape_ms:>12.2f}"
                f"{r.max_xy_error_mm:>11.2f}{r.rms_xy_error_mm:>11.2f}"
            )
        for f in self.refusals:
            rows.append(f"refused: {f['config']} on {f['sheet']}: {f['reason']}")
        return "\n".join(rows)

    def to_json(self) -> dict:
        keys = ("config", "dof", "discovery_ms", "model_ms", "reshape_ms", "max_xy_error_mm", "rms_xy_error_mm", "plot")
        return {
            "runs": [{k: getattr(r, k) for k in keys} for r in self.runs],
            "refusals": self.refusals,
            "model_error": self.model_error,
            "models": self.folders,
        }


class Progress:
    """One line per phase, and a percentage while drawing (on a terminal)."""

    def __init__(self, stream=sys.stderr, enabled: bool = True) -> None:
        self.stream, self.enabled = stream, enabled
        self.tty = enabled and stream.isatty()

    def phase(self, text: str) -> None:
        if self.enabled:
            self.stream.write(f"[plugwork demo] {text}\n")
            self.stream.flush()

    def fraction(self, label: str, x: float) -> None:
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


def _teach(rt: Runtime, rig: VirtualRig, teach: TeachPlugin, corners) -> Sheet:
    """A person guides the tip to each corner and presses 'record'; the teach plugin sees
    only the measured joints, so the sheet is where the hand really brought the pen."""
    teach.begin(rt)
    teach.clear()
    rest = teach.tip(rt)
    for corner in corners:
        guide(rt, rig.hand, teach, corner)
        teach.record(rt)
    sheet = teach.sheet()
    guide(rt, rig.hand, teach, rest)  # and brings the arm back to where it was before letting go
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


def run_demo(catalog: Catalog, out: Path, *, quick: bool = False, drawing: str | None = None,
             model_error: ModelErrorSpec = MODEL_ERROR, progress: Progress | None = None) -> DemoReport:
    progress = progress or Progress(enabled=False)
    strokes = load_drawing(drawing or ("square" if quick else "star_in_circle"))
    if quick:
        strokes = [0.5 * s for s in strokes]  # fit() rescales; the half-size sheet below keeps it small
    ensure_folder(out)
    warm_up()  # load the compiled controller once, so that no phase below is timed with it

    progress.phase("bolting together the 4-DOF pen arm on the virtual bus")
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(model_error=model_error))
    control = ControllerPlugin(PAPER_STACK)
    teach = TeachPlugin(control)
    draw = DrawPlugin(control)
    rt = Runtime(rig, catalog, [teach, draw, control], out=out / "models", name="plugwork")
    rt.start()
    first = rt.reconfigurations[0]
    progress.phase(f"discovered {rt.robot.dof} DOF in {first.phases_ms['total']:.1f} ms -> {first.folder}")

    corner, w, h = SHEET_1
    if quick:
        w, h = w / 2, h / 2
    c = np.asarray(corner)
    progress.phase("teaching sheet 1 by hand (gravity compensation only)")
    sheet1 = _teach(rt, rig, teach, [c, c + [w, 0, 0], c + [0, h, 0]])
    progress.phase("drawing on sheet 1")
    ref, act, emax, erms = _draw(rt, draw, sheet1, strokes, progress, "sheet 1")
    runs = [DrawingRun("4-DOF arm, sheet 1", rt.robot.dof, first.phases_ms["read"] + first.phases_ms["discover"],
                       first.phases_ms["model"], first.phases_ms["reshape"], emax, erms, "", ref, act)]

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

    label, module, parent, connector = NEW_JOINT
    progress.phase(f"plugging in one more joint module ({module}) between {parent} and the wrist")
    rig.insert(label, module, parent, connector)
    n_before = len(rt.reconfigurations)
    _wait(rt, lambda: len(rt.reconfigurations) > n_before and not rt.holding, 5.0, "rediscovery")
    second = rt.reconfigurations[-1]
    if not second.ok:
        raise PlugworkError(f"demo: rediscovery failed: {second.reason}")
    progress.phase(f"rediscovered {rt.robot.dof} DOF and reshaped in {second.phases_ms['total']:.1f} ms -> {second.folder}")
    rt.run(0.5)
    progress.phase("teaching sheet 2 by hand (the 5-DOF arm reaches it)")
    sheet2 = _teach(rt, rig, teach, corners2)
    progress.phase("drawing on sheet 2")
    ref, act, emax, erms = _draw(rt, draw, sheet2, strokes, progress, "sheet 2")
    runs.append(DrawingRun("5-DOF arm, sheet 2", rt.robot.dof, second.phases_ms["read"] + second.phases_ms["discover"],
                           second.phases_ms["model"], second.phases_ms["reshape"], emax, erms, "", ref, act))

    for r, sheet, name in zip(runs, (sheet1, sheet2), ("arm4_sheet1.png", "arm5_sheet2.png")):
        r.plot = name
        _plot(r, sheet, out / name)
    report = DemoReport(runs, refusals, {**model_error.model_dump(), "friction": True},
                        [str(x.folder) for x in rt.reconfigurations if x.folder])
    write_all(out, {"report.json": json.dumps(report.to_json(), indent=2) + "\n"})
    return report


def _plot(run: DrawingRun, sheet: Sheet, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6 * sheet.height / sheet.width + 0.6))
    ax.plot(run.reference_xy[:, 0] * 1e3, run.reference_xy[:, 1] * 1e3, "--", lw=1.2, label="reference")
    ax.plot(run.actual_xy[:, 0] * 1e3, run.actual_xy[:, 1] * 1e3, lw=1.0, label="actual")
    ax.set_xlim(0, sheet.width * 1e3)
    ax.set_ylim(0, sheet.height * 1e3)
    ax.set_aspect("equal")
    ax.set_xlabel("x on the sheet [mm]")
    ax.set_ylabel("y on the sheet [mm]")
    ax.set_title(f"{run.config}: max {run.max_xy_error_mm:.2f} mm, RMS {run.rms_xy_error_mm:.2f} mm (x-y)")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
