"""`plugwork bench model`: snapshot -> URDF/SRDF -> Pinocchio model, warm and cold."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time

import numpy as np
import pinocchio as pin

from ..assembly.random_trees import random_assembly_of_size
from ..bus.slave.virtual import build_virtual_bus
from ..catalog import load_catalog
from ..examples import load_example
from ..model import build_robot
from .timing import interleaved_ratio, median_seconds


def bench_model(args) -> dict[str, tuple[float, str]]:
    """`plugwork bench model`: snapshot → model, warm and cold, and the façade's cost."""
    repeat = args.repeat or 100
    catalog = load_catalog()
    arm5 = build_virtual_bus(load_example("arm5_pen"), catalog).snapshot()
    tree100 = build_virtual_bus(random_assembly_of_size(catalog, 100), catalog).snapshot()
    arm5_s = median_seconds(lambda: build_robot(arm5, catalog), repeat)
    tree_s = median_seconds(lambda: build_robot(tree100, catalog), max(10, repeat // 5))

    cold = []
    with tempfile.TemporaryDirectory() as out:
        for _ in range(3):
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "plugwork", "discover", "--example", "arm5_pen", "--out", out],
                check=True, stdout=subprocess.DEVNULL,
            )
            cold.append(time.perf_counter() - t0)

    dyn = build_robot(arm5, catalog).dynamics
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-1, 1, dyn.nv) for _ in range(3))
    model, data = dyn.model, dyn.data
    rnea = pin.rnea
    facade, raw = interleaved_ratio(lambda: dyn.rnea(q, v, a), lambda: rnea(model, data, q, v, a), 5000)
    return {
        "model_ms_arm5_warm": (arm5_s * 1e3, "ms"),
        "model_ms_tree100_warm": (tree_s * 1e3, "ms"),
        "discover_cold_s": (sorted(cold)[1], "s"),
        "rnea_ratio_to_pinocchio": (facade / raw, "x (rounds interleaved)"),
        "rnea_us_pinocchio": (raw * 1e6, "us"),
    }
