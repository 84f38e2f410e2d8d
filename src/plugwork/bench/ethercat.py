"""`plugwork bench ethercat`: SOEM against the emulator over a veth pair (needs root)."""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from ..app.netns import emulated_link, skip_reason
from ..bus.random_assembly import random_assembly_of_size
from ..bus.soem import SoemBackend, measure_config_init, measure_roundtrip, read_soem
from ..catalog import load_catalog
from ..errors import PlugworkError


def bench_ethercat(args) -> dict[str, tuple[float, str]]:
    """`plugwork bench ethercat`: discovery, SOEM's enumeration and process data against the emulator."""
    reason = skip_reason()
    if reason:
        raise PlugworkError(f"bench ethercat: {reason}")
    repeat = args.repeat or 3
    catalog = load_catalog()
    out: dict[str, tuple[float, str]] = {}
    with tempfile.TemporaryDirectory() as tmp, emulated_link("--example", "arm4_pen") as link:
        for n in (4, 20, 60):
            path = Path(tmp) / f"tree{n}.yaml"
            path.write_text(yaml.safe_dump(random_assembly_of_size(catalog, n).model_dump(mode="json")))
            link.send(f"load {path}")
            samples = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                snapshot = read_soem(link.iface)  # two complete readings that agree
                samples.append(time.perf_counter() - t0)
                if len(snapshot.slaves) != n:
                    raise PlugworkError(f"bench ethercat: {len(snapshot.slaves)} slaves read, {n} on the bus")
            out[f"discovery_ms_{n}"] = (statistics.median(samples) * 1e3, "ms (two readings that agree)")
            out[f"config_init_ms_{n}"] = (float(np.median(measure_config_init(link.iface, repeat))) * 1e3,
                                          "ms (SOEM's enumeration alone)")
        link.send("load " + str(Path(tmp) / "tree4.yaml"))
    for plant, suffix in ((False, ""), (True, "_plant")):
        with emulated_link("--example", "arm7_gripper", *(["--plant", "mujoco"] if plant else [])) as link:
            backend = SoemBackend(link.iface, cycle_timeout_us=20_000)
            try:
                backend.write(np.zeros(len(backend.drives)))
                rt = measure_roundtrip(backend, 5000)
            finally:
                backend.close()
            out[f"pdo_roundtrip_us_median{suffix}"] = (float(np.median(rt) * 1e6), "us")
            out[f"pdo_roundtrip_us_p99{suffix}"] = (float(np.percentile(rt, 99) * 1e6), "us")
            out[f"pdo_lost_frames{suffix}"] = (float(backend.lost_frames), "of 5000")
    return out
