"""`plugwork bench identify`: identification of the 5-DOF arm on a plant whose truth is known."""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..app.options import check_plot_path
from ..catalog import load_catalog
from ..control import PAPER_STACK
from ..control.controller import warm_up
from ..errors import PlugworkError
from ..examples import load_example
from ..identify import Dataset, ExcitePlugin, excite, identify, identify_payload
from ..identify import friction_model as FM
from ..identify.estimate import MIN_SPEED, Identification
from ..runtime import ControllerPlugin, Runtime
from ..sim import ModelErrorSpec, PlantConfig
from ..sim.perturb import Payload, perturb
from ..sim.rig import VirtualRig
from ..store import ModuleStore
from .timing import median_seconds

EXCITATION_S = 20.0
#: the demo's plant error: masses and inertias ±5 %, CoMs ±2 mm, friction ±20 %, per unit
ERROR = ModelErrorSpec(mass=0.05, inertia=0.05, com=0.002, friction=0.2, seed=7)
PAYLOAD_KG = 0.8
GEAR_STIFFNESS = 1e4  # N m/rad: a harmonic drive of this size (the torsional stiffness of a CSG-20's class)


def identification_rig(store: ModuleStore | None = None, payload: Payload | None = None, example: str = "arm5_pen",
                       plant: PlantConfig = PlantConfig()):
    """A runtime on a simulated rig with the demo's plant error (and a payload), ready to excite."""
    catalog = load_catalog()
    rig = VirtualRig(load_example(example), catalog, plant.model_copy(update={"model_error": ERROR, "payload": payload}))
    control = ControllerPlugin(PAPER_STACK)
    plugin = ExcitePlugin(control)
    rt = Runtime(rig, catalog, [control, plugin], store=store)
    rt.start()
    return rig, rt, plugin


def true_friction(rig: VirtualRig, spec: ModelErrorSpec) -> dict[str, tuple[float, float]]:
    """The plant's own viscous and Coulomb friction per joint (what identification should find)."""
    return {e.name: (e.joint.friction.viscous, e.joint.friction.coulomb) for e in perturb(rig.robot.bodies, spec).actuated}


def friction_at_operating_point(rig: VirtualRig, result: Identification, data: Dataset) -> dict[str, tuple[float, float]]:
    """Per joint the data moved: (the plant's true friction torque, the identified law's) at
    the joint's mean speed and transmitted torque during the excitation, both directions
    averaged (a direction's extra friction and a sensor's offset cancel, as they do for the
    controller going back and forth)."""
    moving = np.abs(data.v) > MIN_SPEED
    speed = np.array([np.abs(data.v[moving[:, k], k]).mean() if moving[:, k].any() else 0.0 for k in range(data.v.shape[1])])
    load = np.abs(data.tau).mean(axis=0)
    plant, names = rig.plant, [j.name for j in rig.robot.joints]
    t = float(plant.data.time)
    true = 0.5 * (np.abs(plant.law.torque(speed, load, t)) + np.abs(plant.law.torque(-speed, load, t)))
    out = {}
    for k, name in enumerate(names):
        law = result.friction_laws.get(name)
        if law is None:
            continue
        s = result.stribeck_speed or 1.0
        ident = 0.5 * (abs(FM.torque(law, speed[k], load[k], s)) + abs(FM.torque(law, -speed[k], load[k], s)))
        out[name] = (float(true[k]), float(ident))
    return out


def _figures(plant: PlantConfig, timed: bool = False) -> tuple[dict[str, tuple[float, str]], Identification]:
    """One identification of the 5-DOF arm in one world, against the world's truth; `timed`:
    with the excitation's wall time and the estimate's (three more estimates)."""
    rig, rt, plugin = identification_rig(plant=plant)
    t0 = time.perf_counter()
    data = excite(rt, plugin, EXCITATION_S)
    t_excite = time.perf_counter() - t0
    result = identify(rt.robot, data)
    found = friction_at_operating_point(rig, result, data)
    err = [abs(ident - true) / true for true, ident in found.values()]
    timing = {"excitation_wall_s": (t_excite, "s"),
              "identify_compute_s": (median_seconds(lambda: identify(rt.robot, data), 3, warmup=0), "s")} if timed else {}
    return {
        **timing,
        "samples": (float(len(data)), ""),
        "condition_number": (result.condition, ""),
        "parameter_directions": (float(result.rank), f"of {result.parameters}"),
        "friction_error_max_pct": (100 * max(err), "% (friction torque at each joint's operating point)"),
        "rms_ratio_min": (float(np.min(result.rms_before / result.rms_after)), "x (catalog / identified, held out)"),
        "rms_after_max_nm": (float(result.rms_after.max()), "N m"),
        "friction_terms": (float(sum(len(law) for law in result.friction_laws.values())), "terms in all the joints' laws"),
    }, result


def bench_identify(args) -> dict[str, tuple[float, str]]:
    """`plugwork bench identify`: identification on the demo's plant against its known truth,
    in the realistic world and in the ideal one; `--sweep`: against noise and friction."""
    warm_up()
    if getattr(args, "sweep", False):
        return sweep(check_plot_path(args.plot or "identify_sweep.png"))
    realistic, result = _figures(PlantConfig(), timed=True)
    ideal, _ = _figures(PlantConfig(profile="ideal"))
    # elastic gears (GEAR_STIFFNESS on every joint): the link-side torque sensors do not see the
    # gears' friction, which acts on the motors' side; the figures say what that leaves
    elastic, _ = _figures(PlantConfig(overrides={"gear_stiffness": GEAR_STIFFNESS}))
    with tempfile.TemporaryDirectory() as tmp:  # a tool picked up after the units were identified
        store = ModuleStore(Path(tmp) / "modules.sqlite")
        store.identified("bench", "full", result.units.values(), result.summary())
        _, rt_p, plugin_p = identification_rig(store, Payload(mass=PAYLOAD_KG))
        payload = identify_payload(rt_p.robot, excite(rt_p, plugin_p, EXCITATION_S / 2)).payload
    return {
        "excitation_s": (EXCITATION_S, "s"),
        **realistic,
        "identify_s": (EXCITATION_S + realistic["identify_compute_s"][0], "s"),
        **{f"{k}_ideal": v for k, v in ideal.items()},
        **{f"{k}_elastic": v for k, v in elastic.items()},
        "payload_mass_error_pct": (100 * abs(payload.mass - PAYLOAD_KG) / PAYLOAD_KG, "%"),
    }


#: the sweep's axes: sensor noise as a multiple of the realistic modules', and the friction
#: law's departure from viscous + Coulomb (Stribeck ratio, direction asymmetry, load friction)
NOISE_SCALES = (0.0, 1.0, 3.0, 10.0)
MISMATCH = {"none": (1.0, 0.0, 0.0), "typical": (1.3, 0.05, 0.01), "strong": (2.0, 0.15, 0.03)}


def sweep(plot: Path) -> dict[str, tuple[float, str]]:
    """Identification's error against sensor noise and friction mismatch: a table (the
    figures) and a plot."""
    out: dict[str, tuple[float, str]] = {}
    grid = np.full((len(MISMATCH), len(NOISE_SCALES), 2), np.nan)
    for i, (name, (ratio, asym, load)) in enumerate(MISMATCH.items()):
        for k, scale in enumerate(NOISE_SCALES):
            over = {"stribeck_ratio": ratio, "coulomb_asymmetry": asym, "load_friction": load,
                    "velocity_noise": 1e-3 * scale, "torque_noise": 0.02 * scale, "torque_offset": 0.05 * scale,
                    # coarser encoders with the noise: a bit less per doubling
                    "encoder_bits": None if scale == 0 else 19 - int(round(np.log2(scale)))}
            key = f"{name}_noise{scale:g}x"
            try:
                figures, _ = _figures(PlantConfig(overrides=over))
            except PlugworkError as e:
                out[f"{key}_refused"] = (str(e).split(":")[0], "")
                continue
            grid[i, k] = figures["friction_error_max_pct"][0], figures["rms_ratio_min"][0]
            out[f"{key}_friction_error_max_pct"] = figures["friction_error_max_pct"]
            out[f"{key}_rms_ratio_min"] = figures["rms_ratio_min"]
            print(f"[bench identify] friction {name}, noise {scale:g}x: friction error {grid[i, k, 0]:.1f} %, "
                  f"residual {grid[i, k, 1]:.1f}x lower", file=sys.stderr, flush=True)
    _plot_sweep(grid, plot)
    out["plot"] = (str(plot), "")
    return out


def _plot_sweep(grid: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(len(NOISE_SCALES))
    for i, name in enumerate(MISMATCH):
        axes[0].plot(x, grid[i, :, 0], "o-", label=f"friction mismatch: {name}")
        axes[1].plot(x, grid[i, :, 1], "o-", label=f"friction mismatch: {name}")
    axes[0].axhline(10, color="grey", ls="--", lw=1, label="target 10 %")
    axes[1].axhline(3, color="grey", ls="--", lw=1, label="target 3x")
    for ax, title in zip(axes, ("largest friction error at the operating point [%]",
                                "smallest residual fall, catalog / identified [x]")):
        ax.set_xticks(x, [f"{s:g}x" for s in NOISE_SCALES])
        ax.set_xlabel("sensor noise (multiple of the realistic modules')")
        ax.set_title(title, fontsize=9)
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("plugwork identify on the 5-DOF arm: where it breaks", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
