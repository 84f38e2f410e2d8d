"""`plugwork serve`: the robot's loop in a process of its own, and the HTTP + WebSocket service over it."""

from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ..catalog import Catalog
from ..sim.plant import PlantConfig
from ..runtime.priority import service_priority
from .guard import LOOPBACK
from .host import RobotHost
from .loop_process import LoopHost

ENV_TOKEN = "PLUGWORK_TOKEN"


@dataclass
class ServeOptions:
    """What `plugwork serve` runs: the bus or example, address, token, output folder, rates, store."""

    host: str = "127.0.0.1"
    port: int = 8321
    token: str | None = None
    out: Path | None = None
    rate_hz: float = 1000.0
    watch_hz: float = 5.0
    scan_timeout: float = 10.0  # soem: seconds to read the bus until two readings agree
    store: Path | str | None = None  # the module store (a file or a postgresql:// URL); None: none
    plant: PlantConfig = PlantConfig()  # the simulated rig's world (not a real bus's)
    record: Path | None = None  # the run as an MCAP file
    foxglove: int | None = None  # the port of the live view in Foxglove (None: none)
    allow_hosts: tuple[str, ...] = ()  # host names requests may name besides the address served and loopback


def make_token(given: str | None) -> str:
    """A random access token (when neither --token nor PLUGWORK_TOKEN gives one)."""
    token = given or os.environ.get(ENV_TOKEN) or secrets.token_urlsafe(24)
    if len(token) < 8:
        from ..errors import PlugworkError

        raise PlugworkError("--token: at least 8 characters (it is all that stands between the network and the robot)")
    return token


def host_for(example: str | None, bus: str | None, catalog: Catalog, opts: ServeOptions, mounts: dict[int, float]) -> RobotHost:
    """A simulated rig of an example (arm4_pen by default) or of an assembly file, or a real bus."""
    from ..assembly import load_assembly
    from ..bus.slave.virtual import mounts_of
    from ..errors import PlugworkError
    from ..examples import load_example
    from ..sim.rig import VirtualRig

    if bus and bus.startswith("soem:"):
        from ..bus.master.soem import catalog_backend

        backend = catalog_backend(bus.partition(":")[2], catalog, scan_timeout=opts.scan_timeout, period_s=1.0 / opts.rate_hz)
        return RobotHost(backend, catalog, out=opts.out, mounts=mounts, rate_hz=opts.rate_hz, watch_hz=opts.watch_hz,
                         store=opts.store, record=opts.record, foxglove=_live(opts))
    if bus and not bus.startswith("virtual:"):
        raise PlugworkError(f"--bus {bus!r}: expected virtual:ASSEMBLY.yaml or soem:IFNAME")
    assembly = load_assembly(bus.partition(":")[2]) if bus else load_example(example or "arm4_pen")
    rig = VirtualRig(assembly, catalog, opts.plant.model_copy(update={"rate_hz": opts.rate_hz}))
    return RobotHost(rig, catalog, rig=rig, out=opts.out, mounts={**mounts_of(assembly), **mounts},
                     rate_hz=opts.rate_hz, watch_hz=opts.watch_hz, store=opts.store, record=opts.record,
                     foxglove=_live(opts))


def _live(opts: ServeOptions) -> tuple[str, int] | None:
    """Foxglove's WebSocket server on the address served (loopback unless --host says otherwise)."""
    return (opts.host, opts.foxglove) if opts.foxglove is not None else None


def serve(host: "RobotHost | LoopHost", opts: ServeOptions, token: str) -> None:
    """Start the robot, serve until Ctrl-C, then hold the robot and stop the loop."""
    import uvicorn

    from .api import create_app

    if opts.host not in LOOPBACK:
        print(f"plugwork: warning: serving on {opts.host}: anyone who can reach it and has the token can move the robot",
              file=sys.stderr)
    if opts.host in ("0.0.0.0", "::") and not opts.allow_hosts:
        print("plugwork: requests must name this machine as 127.0.0.1 or localhost; give --allow-host NAME for "
              "each name or address other machines use to reach it", file=sys.stderr)
    service_priority()  # the loop process and every thread started from here on inherit it
    # the app first: building its schemas holds the interpreter for ~0.1 s, which a loop in this
    # process would spend without process data (past the drives' watchdog on a real bus)
    app = create_app(host, token, (opts.host, *opts.allow_hosts))
    host.start()
    config = uvicorn.Config(app, host=opts.host, port=opts.port, log_level="warning", lifespan="off")
    server = uvicorn.Server(config)
    shown = f"[{opts.host}]" if ":" in opts.host else opts.host
    print(f"plugwork: {host.dof}-DOF robot, serving at http://{shown}:{opts.port}/?token={token}", flush=True)
    if host.live_port is not None:
        print(f"plugwork: live in Foxglove at ws://{shown}:{host.live_port} (no token: anyone who reaches it sees "
              "the robot)", flush=True)
    if isinstance(host, LoopHost):
        print(f"plugwork: the robot's loop runs in process {host.pid}", flush=True)
    # uvicorn stops on SIGINT/SIGTERM and then raises the signal again: let that land here,
    # so the robot is held and the loop stopped before the process ends
    stopped: list[int] = []
    previous = {sig: signal.signal(sig, lambda s, f: stopped.append(s)) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        server.run()
    finally:  # a second Ctrl-C or SIGTERM while the robot is being held and its loop stopped waits for that
        host.stop()
        print("plugwork: robot held, loop stopped", flush=True)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def launch(token: str, *args: str, timeout: float = 60.0) -> tuple[subprocess.Popen, str, str]:
    """`plugwork serve ARGS` in a child process on a free loopback port, returned once it
    answers: (the process, its URL, the line it printed). For benchmarks and tests."""
    import httpx

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "plugwork", "serve", "--port", str(port), *args],
                            env={**os.environ, ENV_TOKEN: token}, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    line = proc.stdout.readline()  # printed once the robot runs, just before the server listens
    url = f"http://127.0.0.1:{port}"
    end = time.monotonic() + timeout
    while True:
        try:
            if httpx.get(url + "/api/v1/health", timeout=2).json().get("ok"):
                return proc, url, line
        except httpx.HTTPError:
            pass
        if proc.poll() is not None or time.monotonic() > end:
            proc.kill()
            raise RuntimeError(f"plugwork serve did not come up: {line}{proc.stderr.read()}")
        time.sleep(0.05)
