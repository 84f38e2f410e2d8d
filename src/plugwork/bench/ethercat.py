"""`plugwork bench ethercat`: SOEM against the emulator over a veth pair (needs root)."""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from ..app.netns import EMULATOR_RET_US, emulated_link, skip_reason
from ..assembly.random_trees import random_assembly_of_size
from ..bus.master.soem import SoemBackend, measure_config_init, measure_roundtrip, read_soem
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
    out.update(_bench_drives(catalog, repeat))
    out.update(_bench_poll(repeat))
    return out


def _bench_poll(repeat: int) -> dict[str, tuple[float, str]]:
    """The longest gap between two process-data cycles of a 1 kHz loop while the bus is
    polled from another thread (arm7_gripper, 11 slaves): with the poll's datagrams read by
    the loop one a cycle (`bus.poll`), and sent by the watcher all at once, as before."""
    import threading

    out: dict[str, tuple[float, str]] = {}
    with emulated_link("--example", "arm7_gripper", "--plant", "mujoco") as link:
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000)
        stop, starts = threading.Event(), []

        def loop() -> None:
            n = len(backend.drives)
            while not stop.is_set():
                starts.append(time.perf_counter())
                backend.write(np.zeros(n), np.ones(n, dtype=bool))
                backend.advance()
                time.sleep(max(0.0, starts[-1] + 1e-3 - time.perf_counter()))

        thread = threading.Thread(target=loop, daemon=True)
        thread.start()
        try:
            time.sleep(0.5)
            for key, sweep in (("spread", backend._poll.sweep), ("at_once", lambda: backend._poll.sweep(at_once=True))):
                gaps = []
                for _ in range(5 * repeat):
                    t0 = time.perf_counter()
                    sweep()
                    t1 = time.perf_counter()
                    during = [b - a for a, b in zip(starts, starts[1:]) if b >= t0 and a <= t1]
                    gaps.append(max(during, default=t1 - t0))
                    time.sleep(0.05)
                out[f"poll_gap_ms_max_{key}"] = (max(gaps) * 1e3, f"ms (longest cycle gap during {len(gaps)} polls)")
                out[f"poll_gap_ms_median_{key}"] = (statistics.median(gaps) * 1e3, "ms (median over the polls of each one's longest gap)")
        finally:
            stop.set()
            thread.join()
            backend.close()
    return out


def _seven_drives(catalog) -> dict:
    """arm7_gripper with a CiA 402 drive in each of its seven joints (a bus benchmark: the
    straight medium joints take the medium elbow's drive module)."""
    from ..examples import load_example

    variant = {"joint_straight_m": "joint_elbow_m_cia402",
               **{d.variant_of: d.name for d in catalog.by_code.values() if d.variant_of and d.joint is not None}}
    a = load_example("arm7_gripper").model_dump(mode="json")
    for m in a["modules"]:
        m["module"] = variant.get(m["module"], m["module"])
    a["name"] = "arm7_cia402"
    return a


def _bench_drives(catalog, repeat: int) -> dict[str, tuple[float, str]]:
    """Seven CiA 402 drives: SDO round trips, their mapping, the way to "operation enabled",
    and the distributed clocks while the process data runs."""
    from ..bus.master import soem
    from ..bus.standard import cia402
    from ..bus.master import drive
    from ..bus.master.sdo import Bus
    from ..bus.slave.virtual import cia402_expectation

    out: dict[str, tuple[float, str]] = {}
    with tempfile.TemporaryDirectory() as tmp, soem.frame_patience(EMULATOR_RET_US):
        path = Path(tmp) / "arm7_cia402.yaml"
        path.write_text(yaml.safe_dump(_seven_drives(catalog), sort_keys=False))
        with emulated_link("--assembly", str(path)) as link:
            with Bus(link.iface) as bus:
                drives = [p for p in range(1, len(bus.master.slaves) + 1) if soem.is_cia402(bus.slave(p))]
                if len(drives) != 7:
                    raise PlugworkError(f"bench ethercat: {len(drives)} CiA 402 drives found, 7 built")
                read, write = soem.sdo_access(bus.slave(drives[0]))
                samples = []
                for _ in range(200):
                    t0 = time.perf_counter()
                    read(cia402.STATUSWORD, 0)
                    samples.append(time.perf_counter() - t0)
                out["sdo_expedited_ms"] = (statistics.median(samples) * 1e3, "ms (median of 200 uploads of 0x6041)")
                mapping = []
                for p in drives:
                    read, write = soem.sdo_access(bus.slave(p))
                    t0 = time.perf_counter()
                    drive.set_up(read, write)
                    mapping.append(time.perf_counter() - t0)
                out["pdo_mapping_ms_per_slave"] = (statistics.median(mapping) * 1e3, "ms (written and read back, median of 7)")
            to_op, errors = [], []
            for _ in range(repeat):
                t0 = time.perf_counter()
                backend = SoemBackend(link.iface, cycle_timeout_us=20_000, expect=cia402_expectation(catalog),
                                      watchdog_ms=250)
                try:
                    n = len(backend.drives)
                    for _ in range(1000):
                        if all(j.state == cia402.ENABLED for j in backend.joints):
                            break
                        backend.write(np.zeros(n))
                        backend.advance()
                    else:
                        raise PlugworkError("bench ethercat: the drives did not reach operation enabled in 1000 cycles")
                    to_op.append(time.perf_counter() - t0)
                    for k in range(2000):
                        backend.write(np.zeros(n), np.ones(n, dtype=bool))
                        backend.advance()
                        if k % 20 == 19:
                            errors.append(max(soem.sync_errors(backend.master, backend._dc_slaves).values()))
                finally:
                    backend.close()
    out["time_to_op_s_cia402_7"] = (statistics.median(to_op), "s (open master to operation enabled, seven drives)")
    out["dc_sync_error_ns_p99"] = (float(np.percentile(errors, 99)), "ns (0x092C of every DC slave while the process data runs)")
    return out
