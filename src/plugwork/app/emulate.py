"""`plugwork emulate`: serve a simulated robot's EtherCAT ring on a network interface.

A raw AF_PACKET socket takes every EtherCAT frame that arrives on the interface, the ring
of ESC models processes it (bus.emulator), and the frame goes back. With a plant, each
process-data frame is one plant step: the drives' torque references in, their position,
velocity and measured torque out (a hardware-in-the-loop twin). A Unix datagram socket
takes hot-plug and fault commands while it runs.
"""

from __future__ import annotations

import select
import socket
import struct
from pathlib import Path

import numpy as np

from ..bus import frames as F
from ..bus.emulator import EmulatedRing, Faults
from ..errors import PlugworkError
from ..sim.rig import VirtualRig


class Emulator:
    def __init__(self, rig: VirtualRig, faults: Faults | None = None, plant: bool = False) -> None:
        self.rig = rig
        self.plant = plant
        self.ring = EmulatedRing(rig.bus.ring(), faults)
        self._index_drives()

    def _index_drives(self) -> None:
        drives = {esc.identity.serial: esc for esc in self.ring.ring if esc.identity.process_data}
        self.drives = [drives[s] for s in self.rig.serials]

    def handle(self, frame: bytes) -> bytes | None:
        before = self.ring.process_frames
        out = self.ring.handle(frame)
        if self.plant and self.ring.process_frames > before:
            self._step_plant()
        return out

    def _step_plant(self) -> None:
        tau = np.array([struct.unpack("<f", esc.outputs())[0] for esc in self.drives])
        self.rig.write(tau)
        self.rig.advance()
        s = self.rig.read()
        for esc, q, v, t in zip(self.drives, s.q, s.v, s.tau):
            esc.set_inputs(struct.pack("<fff", q, v, t))

    def command(self, text: str) -> str:
        """plug LABEL MODULE PARENT CONNECTOR | insert … | unplug LABEL | load ASSEMBLY.yaml | stuck POS | drop FRACTION"""
        words = text.split()
        try:
            if words[0] in ("plug", "insert") and len(words) == 5:
                getattr(self.rig, words[0])(*words[1:])
            elif words[0] == "unplug" and len(words) == 2:
                self.rig.unplug(words[1])
            elif words[0] == "load" and len(words) == 2:
                from ..bus.assembly import load_assembly

                self.rig = VirtualRig(load_assembly(words[1]), self.rig.catalog, self.rig.config)
                self.ring.set_ring(self.rig.bus.ring())
                self._index_drives()
                return "ok"
            elif words[0] == "stuck" and len(words) == 2:
                self.ring.faults.stuck.add(int(words[1]))
            elif words[0] == "drop" and len(words) == 2:
                self.ring.faults.drop = float(words[1])
            else:
                return f"error: unknown command {text!r}"
        except Exception as e:  # a bad command must not stop the bus
            return f"error: {type(e).__name__}: {e}"
        self._replug()
        return "ok"

    def _replug(self) -> None:
        """Units that stayed where they were keep their registers (address, state, mappings).
        New units, and units that were unplugged to make room (power comes through the
        connectors), start again in INIT at station address 0, as real ones would."""
        old = {_path(esc): esc for esc in self.ring.ring}
        ring = self.rig.bus.ring()
        for esc in ring:
            prev = old.get(_path(esc))
            if prev is not None and prev.identity == esc.identity:
                esc.mem[:] = prev.mem
        self.ring.set_ring(ring)
        self._index_drives()

    def serve(self, iface: str, control: Path | None = None, ready=None) -> None:
        try:
            sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(F.ETHERTYPE))
            sock.bind((iface, F.ETHERTYPE))
        except PermissionError:
            raise PlugworkError(f"{iface}: raw sockets need root or CAP_NET_RAW") from None
        except OSError as e:
            raise PlugworkError(f"{iface}: cannot open the interface: {e.strerror}") from None
        ctl = None
        if control is not None:
            control.unlink(missing_ok=True)
            ctl = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            ctl.bind(str(control))
        if ready is not None:
            ready()
        watch = [sock] + ([ctl] if ctl else [])
        while True:
            readable, _, _ = select.select(watch, [], [])
            if sock in readable:
                out = self.handle(sock.recv(4096))
                if out is not None:
                    sock.send(out)
            if ctl is not None and ctl in readable:
                text, peer = ctl.recvfrom(4096)
                text = text.decode()
                if text.strip() == "quit":
                    return
                reply = self.command(text)
                if peer:
                    ctl.sendto(reply.encode(), peer)


def _path(esc) -> tuple:
    """Where a unit hangs: the labels and ports from the master down to it."""
    path = []
    while esc is not None:
        up = esc.upstream
        path.append((esc.label, up[1] if up else None))
        esc = up[0] if up else None
    return tuple(path)
