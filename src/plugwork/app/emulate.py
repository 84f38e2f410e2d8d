"""`plugwork emulate`: serve a simulated robot's EtherCAT ring on a network interface.

A raw AF_PACKET socket takes every EtherCAT frame that arrives on the interface, the ring
of ESC models processes it (bus.emulator), and the frame goes back. With a plant, each
process-data frame is one plant step: the drives' torque references in, their position,
velocity and measured torque out (a hardware-in-the-loop twin). When process data stops
(a master re-enumerating, or gone) the plant runs on with the wall clock and the drives
hold on their own (sim.drives), so the motion during a fault can be measured. In lockstep
the plant waits for a late master (up to LOCKSTEP_PATIENCE_S) and keeps its own time, so
that a test on a busy machine measures the master, not the machine's scheduler; hardware
never waits, which the default keeps. A Unix
datagram socket takes hot-plug and fault commands while it runs.
"""

from __future__ import annotations

import json
import select
import socket
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..bus.wire import frames as F
from ..bus.wire.emulator import EmulatedRing, Faults
from ..bus.slave.esc import sii_image
from ..bus.standard import registers as R
from ..bus.standard.layout import tool_bytes, tool_width
from ..bus.standard.objects import IDENTITY, IDENTITY_SERIAL
from ..errors import PlugworkError
from ..sim.rig import VirtualRig

#: in lockstep, how long the plant waits for the next process-data frame before it runs on
#: with the wall clock: longer than a busy machine's stalls, shorter than a re-enumeration
LOCKSTEP_PATIENCE_S = 0.1


class Emulator:
    """The ring and, with `plant`, the physical robot behind it: drives that follow the
    master's torque references while they come and hold on their own when they stop."""

    def __init__(self, rig: VirtualRig, faults: Faults | None = None, plant: bool = False,
                 lockstep: bool = False) -> None:
        self.rig = rig
        self.plant = plant
        self.lockstep = lockstep
        self._plant_s = 0.0  # the plant's own time, which the drives' watchdogs read in lockstep
        self.ring = EmulatedRing(rig.bus.ring(), faults)
        self._last_output: dict[int, float] = {}  # unit serial -> when the master last wrote its outputs
        self._last_step = self._next_free = time.monotonic()
        self.mark()
        self._index_drives()

    def _index_drives(self) -> None:
        drives = {esc.identity.serial: esc for esc in self.ring.ring if esc.identity.process_data and esc.tool is None}
        self.drives = [drives[s] for s in self.rig.serials]
        escs = {esc.identity.serial: esc for esc in self.ring.ring if esc.tool is not None}
        # each acting tool's slave and its catalog actuation: its fingers follow what the master writes
        self.tools = [(escs[c.tool_serial], c.tool_serial, c.actuation) for c in self.rig.robot.chains
                      if c.actuation is not None and c.tool_serial in escs]
        self._rebase_tips()

    def handle(self, frame: bytes) -> bytes | None:
        """One EtherCAT frame through the ring; a process-data frame is one drive cycle
        (and, with a plant, one plant step)."""
        before = self.ring.process_frames
        out = self.ring.handle(frame)
        if self.ring.process_frames > before:
            now = time.monotonic()
            self._step_plant(now)
            self._wait_from(now)
        return out

    def _wait_from(self, now: float) -> None:
        """Until `_next_free` the plant waits for the next process-data frame; then it runs on
        with the wall clock, from `_last_step` (in real time: the frames it missed as well)."""
        dt = self.rig.plant.dt
        if self.lockstep:
            self._next_free = now + LOCKSTEP_PATIENCE_S
            self._last_step = self._next_free - dt
        else:
            self._last_step, self._next_free = now, now + 2 * dt

    def free_run(self, now: float, frame_waiting=lambda: False) -> None:
        """Without process data the robot does not stop in time: step the plant with the wall
        clock, the drives doing what they do without a master. More than 50 steps behind, the
        plant skips the rest. A frame that arrives meanwhile is answered first (`frame_waiting`):
        on a machine too busy to step the plant in real time, the plant lags, not the wire."""
        dt = self.rig.plant.dt
        steps = int((now - self._last_step) / dt)
        if steps > 50:
            self._last_step, steps = now - 50 * dt, 50
        done = 0
        while done < steps and not frame_waiting():
            self._step_plant(now)
            done += 1
        self._last_step += done * dt
        self._next_free = self._last_step + dt

    def _commands(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        """Each drive's torque and whether it holds, from what the master last wrote and when."""
        tau, hold = np.zeros(len(self.drives)), np.zeros(len(self.drives), dtype=bool)
        for k, esc in enumerate(self.drives):
            serial = esc.identity.serial
            if esc.outputs_written or (esc.watchdog_set and serial in self._last_output):
                esc.outputs_written = esc.watchdog_set = False  # a new watchdog time counts from now too
                self._last_output[serial] = now
            last, watchdog = self._last_output.get(serial), esc.watchdog_s()
            tau[k], hold[k] = esc.drive_cycle(last is not None, watchdog > 0 and last is not None and now - last > watchdog)
        return tau, hold

    def _step_plant(self, wall: float) -> None:
        self._plant_s += self.rig.plant.dt
        tau, hold = self._commands(self._plant_s if self.lockstep else wall)
        if not self.plant:  # the drives' state machines run; the joints stand still
            for esc in self.drives:
                esc.drive_measured(0.0, 0.0, 0.0)
            return
        self.rig.write(tau, hold)
        self._tools_follow()
        self.rig.advance()
        s = self.rig.read()
        for esc, q, v, t in zip(self.drives, s.q, s.v, s.tau):
            esc.drive_measured(q, v, t)
        self._tools_report()
        self._track()

    def _tools_follow(self) -> None:
        """Each tool's fingers go where its outputs say, once a master wrote them in OP."""
        for esc, serial, a in self.tools:
            if esc.al_state() == R.AL_OP and esc.outputs_written:
                self.rig.actuate(serial, tool_width(a.output, esc.tool_output(), a.stroke))

    def _tools_report(self) -> None:
        readings = self.rig.tools()
        for esc, serial, a in self.tools:
            if a.input is not None and serial in readings:
                esc.set_inputs(tool_bytes(a.input, readings[serial].width, a.stroke))

    # how much the robot moved since `mark` (the fault campaign's figures) -------------------
    def mark(self) -> None:
        """Remember where the tips are now, for `motion`."""
        self._q0: dict[int, float] = {}
        self.joint_motion = self.tip_motion = 0.0
        self._worst: tuple[int, float] | None = None  # the joint that moved most, and when (plant time)
        self._rebase_tips()

    def _rebase_tips(self) -> None:
        """Tips are measured from where they are now: a change of the rig moves them by geometry."""
        plant = self.rig.plant
        sites = [i for i in range(plant.model.nsite) if plant.model.site(i).name.startswith("ee_")]
        self._tips = [(i, plant.data.site_xpos[i].copy()) for i in sites]

    def _track(self) -> None:
        q, _ = self.rig.plant.joints()
        for serial, qi in zip(self.rig.serials, q):
            moved = abs(qi - self._q0.setdefault(serial, qi))
            if moved > self.joint_motion:
                self.joint_motion, self._worst = moved, (int(serial), self._plant_s)
        data = self.rig.plant.data
        for sid, p0 in self._tips:
            self.tip_motion = max(self.tip_motion, float(np.linalg.norm(data.site_xpos[sid] - p0)))

    def motion(self) -> dict:
        """How far the joints and tips moved since `mark`, and the plant's time."""
        holding = [int(s) for s, h in zip(self.rig.serials, self.rig.drives.holding) if h]
        return {"joint_mrad": self.joint_motion * 1e3, "tip_mm": self.tip_motion * 1e3, "holding": holding,
                "dof": len(self.rig.serials), "plant_s": self._plant_s,
                "worst": None if self._worst is None else {"serial": self._worst[0], "at_plant_s": self._worst[1]}}

    # a person's hands, and faults ------------------------------------------------------------
    def command(self, text: str) -> str:
        """plug LABEL MODULE PARENT CONNECTOR | insert … | unplug LABEL | reassemble ASSEMBLY.yaml
        | load ASSEMBLY.yaml | hand SITE X Y Z | hand SITE off | tip SITE | power-cycle LABEL | stuck POS | unstuck POS | emergency POS CODE [REGISTER]
        | fault POS CODE [sticky] | digital-inputs POS HEX | device POS fixed-mapping|lacks INDEX|broken-complete-access|assignable
        | no-serial POS | crystal POS PPM
        | drop F | bad-wkc F | delay F | mark | motion | states | clocks"""
        words = text.split()
        reset: set[str] = set()
        try:
            if words[0] in ("plug", "insert") and len(words) == 5:
                getattr(self.rig, words[0])(*words[1:])
            elif words[0] == "unplug" and len(words) == 2:
                self.rig.unplug(words[1])
            elif words[0] == "reassemble" and len(words) == 2:  # e.g. a pulled cable put back
                from ..assembly import load_assembly

                self.rig.reassemble(load_assembly(words[1]))
            elif words[0] == "load" and len(words) == 2:
                from ..assembly import load_assembly

                self.rig = VirtualRig(load_assembly(words[1]), self.rig.catalog, self.rig.config)
                self.ring.set_ring(self.rig.bus.ring())
                self._last_output.clear()
                self._index_drives()
                self.mark()
                return "ok"
            elif words[0] == "power-cycle" and len(words) == 2:
                if words[1] not in {_module(e) for e in self.ring.ring}:
                    return f"error: no module {words[1]!r} on the bus"
                reset.add(words[1])
            elif words[0] == "stuck" and len(words) == 2:  # ring position that refuses OP from now on
                self.ring.faults.stuck.add(int(words[1]))
            elif words[0] == "unstuck" and len(words) == 2:
                self.ring.faults.stuck.discard(int(words[1]))
            elif words[0] == "emergency" and len(words) in (3, 4):  # POS CODE [REGISTER]: a slave reports an error
                esc = self.ring.ring[int(words[1]) - 1]
                esc.emergency(int(words[2], 16), int(words[3], 16) if len(words) == 4 else 0x01)
                return "ok"
            elif words[0] == "fault" and len(words) in (3, 4):  # POS CODE [sticky]: a CiA 402 drive faults
                self._drive_at(int(words[1])).drive.fault(int(words[2], 16), sticky=words[3:] == ["sticky"])
                return "ok"
            elif words[0] == "hand" and len(words) in (3, 5):  # SITE X Y Z | SITE off: a person's hand on the robot
                self.rig.hand(None if words[2] == "off" else np.array([float(w) for w in words[2:5]]), words[1])
                return "ok"
            elif words[0] == "tip" and len(words) == 2:  # SITE: where it truly is (base frame, m)
                return json.dumps(self.rig.plant.site_pose(words[1])[:3, 3].tolist())
            elif words[0] == "digital-inputs" and len(words) == 3:  # POS HEX: a drive's switches (0x60FD)
                self._drive_at(int(words[1])).drive.switch_inputs(int(words[2], 16))
                return "ok"
            elif words[0] == "device" and len(words) in (3, 4):  # another kind of drive in its place
                esc = self._drive_at(int(words[1]))
                quirk = {"fixed-mapping": {"fixed_mapping": True, "lacks": ()},
                         "assignable": {"fixed_mapping": False, "lacks": (), "broken_complete_access": False},
                         "lacks": {"lacks": tuple(int(w, 16) for w in words[3:])},
                         "broken-complete-access": {"broken_complete_access": True}}[words[2]]
                esc.device = replace(esc.device, **quirk)
                esc.sii = sii_image(esc.identity, esc.device)
                esc.power_up()
                self._last_output.pop(esc.identity.serial, None)
                return "ok"
            elif words[0] == "no-serial" and len(words) == 2:  # POS: a unit whose SII and 0x1018:04 both say 0
                esc = self.ring.ring[int(words[1]) - 1]
                esc.sii = sii_image(replace(esc.identity, serial_in_sii=False), esc.device)
                if esc.objects is not None:
                    esc.objects.entries[(IDENTITY, IDENTITY_SERIAL)].data = bytes(4)
                return "ok"
            elif words[0] == "crystal" and len(words) == 3:  # POS PPM: its DC unit's crystal runs off by PPM
                self.ring.ring[int(words[1]) - 1].clock.set_drift(float(words[2]), time.monotonic_ns())
                return "ok"
            elif words[0] in ("drop", "bad-wkc", "delay") and len(words) == 2:
                setattr(self.ring.faults, words[0].replace("-", "_"), float(words[1]))
                return "ok"
            elif words == ["mark"]:
                self.mark()
                return "ok"
            elif words == ["motion"]:
                return json.dumps(self.motion())
            elif words == ["states"]:  # each slave's AL state (1 INIT, 2 PRE-OP, 4 SAFE-OP, 8 OP)
                return json.dumps([esc.al_state() for esc in self.ring.ring])
            elif words == ["clocks"]:  # the distributed clocks as they are, against the reference
                return json.dumps(self.ring.clocks())
            else:
                return f"error: unknown command {text!r}"
        except Exception as e:  # a bad command must not stop the bus
            return f"error: {type(e).__name__}: {e}"
        self._replug(reset)
        return "ok"

    def _drive_at(self, position: int):
        esc = self.ring.ring[position - 1]
        if esc.drive is None:
            raise ValueError(f"slave {position} ({esc.label}) is not a CiA 402 drive")
        return esc

    def _replug(self, reset: set[str] = frozenset()) -> None:
        """Units that stayed where they were keep their registers (address, state, mappings).
        New units, units that were unplugged to make room (power comes through the
        connectors) and units power-cycled (`reset`) start again in INIT at station address
        0, as real ones would; their drives hold until the master commands them again."""
        old = {_path(esc): esc for esc in self.ring.ring}
        ring = self.rig.bus.ring()
        for esc in ring:
            prev = old.get(_path(esc))
            if _module(esc) in reset:
                esc.power_up()
            elif prev is not None and prev.identity == esc.identity:
                esc.take_state(prev)
                continue
            self._last_output.pop(esc.identity.serial, None)
        self.ring.set_ring(ring)
        self._index_drives()

    def serve(self, iface: str, control: Path | None = None, ready=None) -> None:
        """Answer EtherCAT frames on the interface until stopped."""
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
            wait = max(0.0, self._next_free - time.monotonic()) if self.plant else None
            readable, _, _ = select.select(watch, [], [], wait)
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
                # building the changed rig takes this process a while; in the world a module
                # is bolted on in no time, so the plant does not run through that while
                self._wait_from(time.monotonic())
                if peer:
                    ctl.sendto(reply.encode(), peer)
            now = time.monotonic()
            if self.plant and now >= self._next_free:
                self.free_run(now, lambda: bool(select.select([sock], [], [], 0)[0]))


def _module(esc) -> str:
    """The module an ESC belongs to (its label is MODULE/escN)."""
    return esc.label.split("/")[0]


def _path(esc) -> tuple:
    """Where a unit hangs: the labels and ports from the master down to it."""
    path = []
    while esc is not None:
        up = esc.upstream
        path.append((esc.label, up[1] if up else None))
        esc = up[0] if up else None
    return tuple(path)
