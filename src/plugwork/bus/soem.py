"""The SOEM backend (PyPI `pysoem`): a real EtherCAT master on a network interface.

SOEM enumerates the slaves (`config_init`) but keeps their open ports to itself, so every
slave's DL status (0x0110) and port descriptor (0x0007) are read here and the project's
own reconstruction runs on them. The register read goes through `CdefSlave._fprd`, which
is private API: the pysoem version is pinned and checked.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass

import numpy as np

from ..errors import PlugworkError
from . import registers as R
from .snapshot import BusSnapshot, SlaveRecord

PYSOEM_VERSION = "1.1.13"
STATE_NAMES = {1: "INIT", 2: "PRE-OP", 3: "BOOT", 4: "SAFE-OP", 8: "OP"}


class SoemError(PlugworkError):
    """The master could not talk to the bus, or the bus did not answer consistently."""


def _pysoem():
    try:
        import pysoem
    except ImportError:
        raise SoemError(f"the SOEM backend needs pysoem=={PYSOEM_VERSION} (pip install pysoem=={PYSOEM_VERSION})") from None
    if getattr(pysoem, "__version__", PYSOEM_VERSION) != PYSOEM_VERSION:
        raise SoemError(f"pysoem {pysoem.__version__} found; plugwork reads registers through its private API "
                        f"and is tested with {PYSOEM_VERSION} only")
    return pysoem


def _open(ifname: str):
    pysoem = _pysoem()
    master = pysoem.Master()
    try:
        master.open(ifname)
    except ConnectionError:
        import os
        import socket

        if ifname not in [name for _, name in socket.if_nameindex()]:
            raise SoemError(f"{ifname}: no such network interface") from None
        if os.geteuid() != 0:
            raise SoemError(f"{ifname}: raw sockets need root or CAP_NET_RAW") from None
        raise SoemError(f"{ifname}: SOEM could not open the interface") from None
    return master


def _retry(pos: int, what: str, read, tries: int = 5):
    """One register read, again if a frame was lost (pysoem tries each datagram once)."""
    for _ in range(tries - 1):
        try:
            return read()
        except Exception:  # pysoem raises its own types for a missing working counter
            pass
    try:
        return read()
    except Exception as e:
        raise SoemError(f"slave {pos}: reading {what} failed {tries} times: {type(e).__name__} {e}") from None


def _read_slaves(master) -> BusSnapshot:
    slaves = []
    for pos, s in enumerate(master.slaves, start=1):
        dl = struct.unpack("<H", _retry(pos, "DL status 0x0110", lambda: s._fprd(R.DL_STATUS, 2)))[0]
        descriptor = _retry(pos, "port descriptor 0x0007", lambda: s._fprd(R.PORT_DESCRIPTOR, 1))[0]
        serial = struct.unpack("<I", _retry(pos, "SII serial", lambda: s.eeprom_read(R.SII_SERIAL)))[0]
        slaves.append(SlaveRecord(position=pos, dl_status=dl, port_descriptor=descriptor, vendor_id=s.man,
                                  product_code=s.id, revision=s.rev, serial=serial))
    return BusSnapshot(slaves=tuple(slaves))


class _Unsettled(Exception):
    """This reading of the bus is not to be believed; read it again."""


def _scan(master, ifname: str) -> BusSnapshot:
    """Two enumerations that must agree and form a tree; the master stays enumerated."""
    from ..topology import reconstruct

    scans = []
    for _ in range(2):
        if master.config_init() <= 0:
            raise SoemError(f"{ifname}: no slave answers (is anything plugged into the master port?)")
        try:
            scans.append(_read_slaves(master))
        except SoemError as e:
            raise _Unsettled(str(e)) from None
    if scans[0] != scans[1]:
        raise _Unsettled("two scans of the bus disagree")
    try:
        reconstruct(scans[0])
    except PlugworkError as e:
        raise _Unsettled(f"inconsistent ring: {e}") from None
    return scans[0]


def _open_scanned(ifname: str, attempts: int):
    """An open master whose enumeration gave a snapshot worth believing, and that snapshot."""
    last = ""
    for _ in range(attempts):
        master = _open(ifname)
        try:
            return master, _scan(master, ifname)
        except _Unsettled as e:
            last = str(e)
            master.close()
        except BaseException:
            master.close()
            raise
    raise SoemError(f"{ifname}: no consistent reading of the bus after {attempts} attempts ({last})")


def read_soem(ifname: str, *, attempts: int = 5) -> BusSnapshot:
    """Enumerate and read every slave; two scans must agree before the snapshot is believed,
    so lost or damaged frames give a retry or a clear error, never a wrong tree."""
    master, snapshot = _open_scanned(ifname, attempts)
    master.close()
    return snapshot


@dataclass
class JointIO:
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray


class SoemBackend:
    """A runtime backend on SOEM: process data in OP (torque out; position, velocity,
    torque in), the bus watched through each slave's DL status, re-enumerated on a change."""

    def __init__(self, ifname: str, *, cycle_timeout_us: int = 2000) -> None:
        self.ifname = ifname
        self.timeout = cycle_timeout_us
        self.master = None
        self._start()

    def _start(self) -> None:
        if self.master is not None:
            self.master.close()
        # the snapshot comes from the very enumeration whose process data is mapped below
        self.master, self._snapshot = _open_scanned(self.ifname, attempts=5)
        master = self.master
        master.config_map()
        drives = [i for i, s in enumerate(master.slaves) if len(s.output) >= 4 and len(s.input) >= 12]
        self.drives = [master.slaves[i] for i in drives]
        self.serials = tuple(self._snapshot.slaves[i].serial for i in drives)
        self._go(4, "SAFE-OP")
        master.send_processdata()
        master.receive_processdata(self.timeout)
        self._go(8, "OP")
        self.expected_wkc = master.expected_wkc
        self.wkc_errors = 0  # frames back with a wrong working counter
        self.lost_frames = 0  # frames not back within the cycle timeout
        self._dl = [_retry(i, "DL status 0x0110", lambda s=s: s._fprd(R.DL_STATUS, 2))
                    for i, s in enumerate(master.slaves, start=1)]
        n = len(self.drives)
        self._state = JointIO(np.zeros(n), np.zeros(n), np.zeros(n))
        self.write(np.zeros(n))
        for _ in range(3):  # the joints' first reading, before anyone controls them
            self.advance()

    def _go(self, state: int, name: str) -> None:
        master = self.master
        master.state = state
        master.write_state()
        reached = master.state_check(state, 200_000)
        if reached != state:
            master.read_state()
            stuck = [f"slave {i} ({s.name}) in {STATE_NAMES.get(s.state & 0x0F, s.state)}, AL status code 0x{s.al_status:04X}"
                     for i, s in enumerate(master.slaves, start=1) if s.state & 0x0F != state]
            raise SoemError(f"{self.ifname}: slaves did not reach {name}: " + "; ".join(stuck))

    # Backend protocol --------------------------------------------------------------------
    def snapshot(self) -> BusSnapshot:
        """The last full reading, refreshed when any slave's DL status changed (a link came or went)."""
        try:
            now = [s._fprd(R.DL_STATUS, 2) for s in self.master.slaves]
        except Exception:
            now = None
        if now != self._dl:
            self._start()
        return self._snapshot

    def read(self) -> JointIO:
        return self._state

    def write(self, tau: np.ndarray) -> None:
        for s, t in zip(self.drives, tau):
            s.output = struct.pack("<f", float(t))

    def advance(self) -> None:
        """One process-data cycle: send the torques, take the joint states."""
        self.master.send_processdata()
        wkc = self.master.receive_processdata(self.timeout)
        if wkc != self.expected_wkc:  # keep the last joint states; the controller runs on
            if wkc < 0:
                self.lost_frames += 1
            else:
                self.wkc_errors += 1
            return
        for i, s in enumerate(self.drives):
            self._state.q[i], self._state.v[i], self._state.tau[i] = struct.unpack("<fff", s.input[:12])

    def close(self) -> None:
        if self.master is not None:
            self.master.state = 1
            self.master.write_state()
            self.master.close()
            self.master = None


def measure_roundtrip(backend: SoemBackend, cycles: int) -> np.ndarray:
    """Seconds per process-data exchange, `cycles` times."""
    out = np.empty(cycles)
    clock = time.perf_counter
    for k in range(cycles):
        t0 = clock()
        backend.advance()
        out[k] = clock() - t0
    return out
