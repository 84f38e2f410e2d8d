"""`plugwork bench app`: a running `plugwork serve`, measured from another process.

The benchmark starts `plugwork serve` (the arm4_pen rig) on a loopback port and acts as
its clients. The loop's period p99 (as the service reports it over the last 2000 cycles)
is taken idle, then while a 100 Hz stream, a client that never reads its stream and
request loops run, in the same run, so the two can be compared. Then the heavy load (the
`_loaded` keys): 40 stream clients at the default rate, 10 that never read, 2000 `GET
state` requests, a design search, and a CPU-bound process on every core.
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import os
import secrets
import statistics
import threading
import time

import numpy as np


def bench_app(args) -> dict[str, tuple[float, str]]:
    """`plugwork bench app`: the service measured from another process."""
    from websockets.sync.client import connect

    from ..client import Client
    from ..service.server import launch

    repeat = args.repeat or 200
    token = secrets.token_urlsafe(16)
    proc, url, _ = launch(token, "--loop", getattr(args, "loop", None) or "process")
    robot = Client(url, token)
    ws_url = f"{url.replace('http', 'ws', 1)}/api/v1/stream?token={token}"
    figures: dict[str, tuple[float, str]] = {}
    try:
        robot.mode("running")
        time.sleep(3.0)
        figures["loop_p99_us_idle"] = (robot.state()["loop"]["period_us_p99"], "us")

        # load: a 100 Hz stream, a client that never reads, and the request loops measured below
        stop = threading.Event()
        received = []

        def stream():
            with connect(ws_url + "&hz=100") as ws:
                t0 = time.perf_counter()
                for message in ws:
                    if json.loads(message)["type"] == "state":
                        received.append(time.perf_counter() - t0)
                    if stop.is_set():
                        return

        slow = connect(ws_url + "&hz=200")  # never read
        reader = threading.Thread(target=stream, daemon=True)
        reader.start()
        t_load = time.perf_counter()
        get_ms = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            robot.state()
            get_ms.append((time.perf_counter() - t0) * 1e3)
        tip = np.array(robot.state()["tips"]["ee_A"]["position"])
        post_ms = []
        for k in range(max(20, repeat // 4)):
            goal = tip + (0.01 if k % 2 else -0.01) * np.array([1.0, 0.0, 1.0])
            t0 = time.perf_counter()
            robot.reference("ee_A", goal.tolist())
            post_ms.append((time.perf_counter() - t0) * 1e3)
        while time.perf_counter() - t_load < 4.0:
            robot.robot()
        figures["loop_p99_us_light"] = (robot.state()["loop"]["period_us_p99"], "us")
        figures["loop_light_over_idle"] = (figures["loop_p99_us_light"][0] / figures["loop_p99_us_idle"][0], "x")
        stop.set()
        slow.close()
        reader.join(timeout=5)
        span = received[-1] - received[0] if len(received) > 1 else float("nan")
        figures["stream_hz"] = ((len(received) - 1) / span, "Hz")
        figures["api_ms_median_get_state"] = (statistics.median(get_ms), "ms")
        figures["api_ms_p99_get_state"] = (float(np.percentile(get_ms, 99)), "ms")
        figures["api_ms_median_post_reference"] = (statistics.median(post_ms), "ms")
        figures["api_ms_p99_post_reference"] = (float(np.percentile(post_ms, 99)), "ms")

        figures.update(_heavy_load(robot, ws_url, repeat))
        figures["loop_loaded_over_idle"] = (figures["loop_p99_us_loaded"][0] / figures["loop_p99_us_idle"][0], "x")

        # hot-plug: the request that plugs a module -> the `reconfigured` event on the stream
        robot.mode("held")
        hotplug = []
        with connect(ws_url + "&hz=20") as ws:
            for k in range(6):
                t0 = time.perf_counter()
                if k % 2 == 0:
                    robot.plug("side", "joint_straight_m", "base", "branch_2")
                else:
                    robot.unplug("side")
                while True:
                    m = json.loads(ws.recv(timeout=10))
                    if m["type"] == "event" and m["event"] == "reconfigured":
                        hotplug.append((time.perf_counter() - t0) * 1e3)
                        break
        figures["hotplug_to_event_ms"] = (statistics.median(hotplug), "ms")
        figures["hotplug_to_event_ms_max"] = (max(hotplug), "ms")
    finally:
        robot.close()
        proc.terminate()
        proc.communicate(timeout=20)  # drains its output too
    return figures


#: the heavy load: stream clients that read, that never read, GET state requests
READERS, SILENT, REQUESTS = 40, 10, 2000


def _spin(stop) -> None:
    while not stop.is_set():
        pass


def _heavy_load(robot, ws_url: str, repeat: int) -> dict[str, tuple[float, str]]:
    """The loop's period, the stream's rate per client and `GET state`'s latency while
    everything a busy lab does runs at once (`_loaded` keys)."""
    from websockets.asyncio.client import connect
    from websockets.sync.client import connect as connect_sync

    from ..examples import TASKS

    ctx = multiprocessing.get_context("spawn")
    stop_spin = ctx.Event()
    hogs = [ctx.Process(target=_spin, args=(stop_spin,), daemon=True) for _ in range(os.cpu_count() or 2)]
    silent = [connect_sync(ws_url + "&hz=200") for _ in range(SILENT)]
    done = threading.Event()
    counts: list[list[float]] = [[] for _ in range(READERS)]

    async def reader(k: int) -> None:
        async with connect(ws_url, max_size=None) as ws:  # the default rate
            while not done.is_set():
                try:
                    message = await asyncio.wait_for(ws.recv(), 1.0)
                except TimeoutError:
                    continue
                if message.startswith('{"type": "state"'):
                    counts[k].append(time.perf_counter())

    async def readers() -> None:
        await asyncio.gather(*(reader(k) for k in range(READERS)))

    streams = threading.Thread(target=lambda: asyncio.run(readers()), daemon=True)
    search = threading.Thread(target=lambda: robot.design((TASKS / "sheet1.yaml").read_text(), budget=400), daemon=True)
    before = robot.state()["loop"]
    for h in hogs:
        h.start()
    streams.start()
    search.start()
    get_ms = []
    try:
        t0 = time.perf_counter()
        for _ in range(REQUESTS if repeat >= 200 else repeat * 10):
            t = time.perf_counter()
            robot.state()
            get_ms.append((time.perf_counter() - t) * 1e3)
        while time.perf_counter() - t0 < 8.0:  # at least 8 s of load, the loop's p99 window (2000 cycles) in it
            time.sleep(0.1)
        after = robot.state()["loop"]
    finally:
        done.set()
        stop_spin.set()
        for h in hogs:
            h.join(5)
        for ws in silent:
            ws.close()
        streams.join(10)
        search.join(120)
    rates = [(len(c) - 1) / (c[-1] - c[0]) for c in counts if len(c) > 1]
    cycles = after["cycles"] - before["cycles"]
    return {
        "loop_p99_us_loaded": (after["period_us_p99"], "us"),
        "loop_overrun_fraction_loaded": ((after["overruns"] - before["overruns"]) / max(1, cycles), ""),
        "stream_hz_loaded": (min(rates) if len(rates) == READERS else 0.0, "Hz"),
        "stream_hz_loaded_median": (statistics.median(rates) if rates else 0.0, "Hz"),
        "api_ms_p99_loaded": (float(np.percentile(get_ms, 99)), "ms"),
        "api_ms_median_loaded": (statistics.median(get_ms), "ms"),
    }
