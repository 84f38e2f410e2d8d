"""`plugwork bench identify`: identification of the 5-DOF arm on a plant whose truth is known."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from ..catalog import load_catalog
from ..control import PAPER_STACK
from ..control.controller import warm_up
from ..examples import load_example
from ..identify import ExcitePlugin, excite, identify, identify_payload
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


def identification_rig(store: ModuleStore | None = None, payload: Payload | None = None, example: str = "arm5_pen"):
    """A runtime on a simulated rig with the demo's plant error (and a payload), ready to excite."""
    catalog = load_catalog()
    rig = VirtualRig(load_example(example), catalog, PlantConfig(model_error=ERROR, payload=payload))
    control = ControllerPlugin(PAPER_STACK)
    plugin = ExcitePlugin(control)
    rt = Runtime(rig, catalog, [control, plugin], store=store)
    rt.start()
    return rig, rt, plugin


def true_friction(rig: VirtualRig, spec: ModelErrorSpec) -> dict[str, tuple[float, float]]:
    """The plant's own viscous and Coulomb friction per joint (what identification should find)."""
    return {e.name: (e.joint.friction.viscous, e.joint.friction.coulomb) for e in perturb(rig.robot.bodies, spec).actuated}


def bench_identify(args) -> dict[str, tuple[float, str]]:
    """`plugwork bench identify`: identification on the demo's plant against its known truth."""
    warm_up()
    rig, rt, plugin = identification_rig()
    t0 = time.perf_counter()
    data = excite(rt, plugin, EXCITATION_S)
    t_excite = time.perf_counter() - t0
    result = identify(rt.robot, data)
    compute = median_seconds(lambda: identify(rt.robot, data), 3, warmup=0)
    truth = true_friction(rig, ERROR)
    err = [abs(result.friction[j][k] - truth[j][k]) / truth[j][k] for j in truth for k in (0, 1)]

    with tempfile.TemporaryDirectory() as tmp:  # a tool picked up after the units were identified
        store = ModuleStore(Path(tmp) / "modules.sqlite")
        store.identified("bench", "full", result.units.values(), result.summary())
        _, rt_p, plugin_p = identification_rig(store, Payload(mass=PAYLOAD_KG))
        payload = identify_payload(rt_p.robot, excite(rt_p, plugin_p, EXCITATION_S / 2)).payload
    return {
        "excitation_s": (EXCITATION_S, "s"),
        "excitation_wall_s": (t_excite, "s"),
        "identify_compute_s": (compute, "s"),
        "identify_s": (EXCITATION_S + compute, "s"),
        "samples": (float(len(data)), ""),
        "condition_number": (result.condition, ""),
        "parameter_directions": (float(result.rank), f"of {result.parameters}"),
        "friction_error_max_pct": (100 * max(err), "%"),
        "rms_ratio_min": (float(np.min(result.rms_before / result.rms_after)), "x"),
        "rms_after_max_nm": (float(result.rms_after.max()), "N m"),
        "payload_mass_error_pct": (100 * abs(payload.mass - PAYLOAD_KG) / PAYLOAD_KG, "%"),
    }
