"""A throw-away network namespace with a veth pair: the emulator on one end, SOEM on the
other (for the tests and `plugwork bench ethercat`; needs root)."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

#: how long SOEM waits for a frame on a link whose mailboxes are answered by the Python
#: emulator (see soem.frame_patience)
EMULATOR_RET_US = 20_000


def skip_reason() -> str | None:
    """Why this machine cannot make an emulated link, or None."""
    if sys.platform != "linux":
        return "network namespaces are Linux only"
    if os.geteuid() != 0:
        return "needs root (network namespaces and raw sockets); CI runs as root"
    if shutil.which("ip") is None:
        return "needs iproute2's ip command (apt-get install iproute2)"
    import importlib.util

    if importlib.util.find_spec("pysoem") is None:
        return "needs pysoem"
    return None


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


class Link:
    """An emulator on the far end of a veth pair, and its control socket."""

    def __init__(self, master_if: str, control: Path, process: subprocess.Popen) -> None:
        self.iface, self.control, self.process = master_if, control, process

    def send(self, command: str, timeout: float = 10.0) -> str:
        """A command to the emulator; its answer."""
        with tempfile.TemporaryDirectory() as tmp:
            me = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            me.bind(str(Path(tmp) / "client"))
            me.settimeout(timeout)
            me.sendto(command.encode(), str(self.control))
            try:
                return me.recv(4096).decode()
            finally:
                me.close()


@contextmanager
def emulated_link(*emulator_args: str, catalog: tuple[str, ...] = ()):
    """Yields a Link; the emulator runs `plugwork [--catalog DIR…] emulate --iface <peer> <args>`
    in the namespace (`catalog`: module folders the physical rig has, beyond the default)."""
    tag = f"{os.getpid() % 10000}{int(time.time() * 1000) % 1000}"
    ns, mine, peer = f"pw{tag}", f"pwm{tag}", f"pwe{tag}"
    tmp = Path(tempfile.mkdtemp(prefix="plugwork-emu-"))
    control = tmp / "control.sock"
    process = None
    try:
        _ip("netns", "add", ns)
        _ip("link", "add", mine, "type", "veth", "peer", "name", peer)
        _ip("link", "set", peer, "netns", ns)
        _ip("link", "set", mine, "up")
        _ip("netns", "exec", ns, "ip", "link", "set", peer, "up")
        process = subprocess.Popen(
            ["ip", "netns", "exec", ns, sys.executable, "-m", "plugwork",
             *(a for folder in catalog for a in ("--catalog", str(folder))), "emulate", "--iface", peer,
             "--control", str(control), *emulator_args],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )
        line = process.stdout.readline()
        if not line.startswith("emulating"):
            raise RuntimeError(f"the emulator did not start: {line}{process.stdout.read()}")
        deadline = time.time() + 10
        while not control.exists() and time.time() < deadline:
            time.sleep(0.02)
        yield Link(mine, control, process)
    finally:
        if process is not None:
            process.kill()
            process.wait()
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        subprocess.run(["ip", "link", "del", mine], capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)
