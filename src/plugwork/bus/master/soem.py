"""The SOEM backend (PyPI `pysoem`): a real EtherCAT master on a network interface.

SOEM enumerates the slaves (`config_init`) but keeps their open ports to itself, so every
slave's DL status (0x0110) and port descriptor (0x0007) are read here and the project's
own reconstruction runs on them. The register read goes through `CdefSlave._fprd`, which
is private API: the pysoem version is pinned and checked.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...errors import BusFault, PlugworkError
from . import dc, probe
from . import drive
from ..standard import cia402
from .poll import Poll
from ..standard.layout import CONTROLWORD_HALT, INPUT_FORMAT, OUTPUT_FORMAT, entry_bytes, tool_entries
from .tool import ToolIO, ToolReading, tool_expectation
from ..standard.objects import IDENTITY, IDENTITY_SERIAL, UNSUPPORTED_ACCESS, ObjectError, emergency_text
from ..standard import registers as R
from ..snapshot import BusSnapshot, SlaveRecord, is_anonymous, unit_serial

log = logging.getLogger("plugwork.bus")

PYSOEM_VERSION = "1.1.13"
STATE_NAMES = {1: "INIT", 2: "PRE-OP", 3: "BOOT", 4: "SAFE-OP", 8: "OP"}
# a poll's one read of a slave's status registers: DL status (0x0110) to AL status code (0x0134)
STATUS_SPAN = R.AL_STATUS_CODE + 2 - R.DL_STATUS
AL_AT, AL_CODE_AT = R.AL_STATUS - R.DL_STATUS, R.AL_STATUS_CODE - R.DL_STATUS


MAILBOX_PROTOCOLS = {0x01: "AoE", 0x02: "EoE", 0x04: "CoE", 0x08: "FoE", 0x10: "SoE", 0x20: "VoE"}


def mailbox_protocols(slave) -> list[str]:
    """The mailbox protocols a slave's SII names (word 0x19: the mailbox's size, 0 for none;
    0x1C: the protocols); none when its EEPROM cannot be read now."""
    try:
        size = struct.unpack("<I", _again(lambda: slave.eeprom_read(R.SII_STD_RX_MAILBOX)))[0] >> 16
        protocols = struct.unpack("<I", _again(lambda: slave.eeprom_read(R.SII_MAILBOX_PROTOCOL)))[0] & 0xFFFF
    except Exception:  # pysoem's own types for a frame lost again and again
        return []
    return [name for bit, name in MAILBOX_PROTOCOLS.items() if size and protocols & bit]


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


def _again(call, tries: int = 5):
    """A register access through SOEM, sent again if its frame was lost or late."""
    for _ in range(tries - 1):
        try:
            return call()
        except Exception:  # pysoem raises its own types for a missing working counter
            pass
    return call()


def read_register(slave, register: int, fmt: str) -> tuple:
    """A slave's ESC register unpacked by `fmt` (struct), read until it answers (`_again`)."""
    return struct.unpack(fmt, _again(lambda: slave._fprd(register, struct.calcsize(fmt))))


def _links(status: list) -> tuple[bytes | None, ...]:
    """Each slave's DL status from a poll's status reads (None: it did not answer)."""
    return tuple(r[:2] if r is not None else None for r in status)


def _interface_error(ifname: str) -> SoemError:
    import os
    import socket

    if ifname not in [name for _, name in socket.if_nameindex()]:
        return SoemError(f"{ifname}: no such network interface")
    if os.geteuid() != 0:
        return SoemError(f"{ifname}: raw sockets need root or CAP_NET_RAW")
    return SoemError(f"{ifname}: could not open the interface")


def _open(ifname: str):
    pysoem = _pysoem()
    master = pysoem.Master()
    try:
        master.open(ifname)
    except ConnectionError:
        raise _interface_error(ifname) from None
    return master


class EnumerationMisread(SoemError):
    """Something SOEM's enumeration read wrong, a frame or a mailbox answer lost, that only
    another enumeration reads again; `lost` says what was lost."""

    def __init__(self, text: str, lost: str) -> None:
        super().__init__(text)
        self.lost = lost


ENUMERATIONS = 3  # tried before what SOEM keeps misreading is refused

#: SOEM's timeouts (µs), shorter than its defaults (made for long rings and slow EEPROMs):
#: SOEM does not send a lost datagram again, it waits out the timeout, so these decide how
#: long a lost frame stalls an enumeration
SOEM_TIMEOUTS = {"ret": 2000, "safe": 5000, "eeprom": 2000, "state": 500_000}



@contextmanager
def frame_patience(ret_us: int):
    """SOEM waits up to `ret_us` for each frame while inside: a drive returns a frame in
    microseconds, the Python emulator on a busy machine in milliseconds, and SOEM takes a
    mailbox answer that comes too late for a lost one (a PDO entry left out, a false packet
    error)."""
    before = SOEM_TIMEOUTS["ret"]
    SOEM_TIMEOUTS["ret"] = max(before, ret_us)
    try:
        yield
    finally:
        SOEM_TIMEOUTS["ret"] = before

def _configure_soem() -> None:
    """Shorter timeouts, and the GIL released in every SOEM call (the loop thread runs while
    an enumeration waits for frames)."""
    settings = _pysoem().settings
    settings.always_release_gil = True
    for name, value in SOEM_TIMEOUTS.items():
        setattr(settings.timeouts, name, value)


def scan(ifname: str, scan_timeout: float = 10.0, progress=None) -> BusSnapshot:
    """Read every slave until two consecutive complete readings agree and form a tree.

    Each datagram is sent until its answer comes back (bus.probe), so a lossy link costs
    time, never a wrong tree; when `scan_timeout` seconds run out the error says why the
    last reading was not believed. `progress(readings, why)` hears of each one that was not."""
    from ...topology import reconstruct

    if not scan_timeout > 0:
        raise SoemError(f"scan timeout {scan_timeout!r}: must be a positive number of seconds")
    try:
        port = probe.RawPort(ifname)
    except OSError:
        raise _interface_error(ifname) from None
    deadline = time.monotonic() + scan_timeout
    previous, readings, last = None, 0, ""
    try:
        while True:
            readings += 1
            try:
                snapshot = probe.read_once(port, deadline)
                reconstruct(snapshot)
                if snapshot == previous:
                    return snapshot
                previous, last = snapshot, "the reading before it disagreed" if previous else "a first reading"
            except probe.NoAnswer as e:
                raise SoemError(f"{ifname}: {e}") from None
            except (probe.Unsettled, PlugworkError) as e:
                previous, last = None, str(e)
            if progress is not None:
                progress(readings, last)
            if time.monotonic() >= deadline:
                raise SoemError(f"{ifname}: no two consecutive readings of the bus agreed within {scan_timeout:g} s "
                                f"({readings} readings, {port.lost} of {port.frames} frames lost; last: {last}); "
                                "raise --scan-timeout or check the cabling")
    finally:
        port.close()


def read_soem(ifname: str, *, scan_timeout: float = 10.0) -> BusSnapshot:
    """The believed snapshot of the bus on `ifname` (see `scan`)."""
    return scan(ifname, scan_timeout)


def _fits(master, snapshot: BusSnapshot) -> str:
    """Why SOEM's enumeration does not match the believed snapshot ('' if it does): SOEM
    tries each datagram once, so a lost frame can leave a slave unaddressed or a wrong
    identity in its table."""
    if len(master.slaves) != len(snapshot.slaves):
        return f"SOEM found {len(master.slaves)} slaves, the bus has {len(snapshot.slaves)}"
    for pos, (s, rec) in enumerate(zip(master.slaves, snapshot.slaves), start=1):
        if (s.man, s.id, s.rev) != (rec.vendor_id, rec.product_code, rec.revision):
            return f"slave {pos}: SOEM read a different identity"
        try:
            station = read_register(s, R.STATION_ADDRESS, "<H")[0]
        except Exception:
            return f"slave {pos}: SOEM cannot address it"
        if station != probe.NODE_OFFSET + pos:
            return f"slave {pos}: station address 0x{station:04X}"
    return ""


def _open_enumerated(ifname: str, scan_timeout: float):
    """A SOEM master whose enumeration matches a believed snapshot, and that snapshot (with
    the unit serials of slaves whose SII says 0 read from their identity object)."""
    deadline = time.monotonic() + scan_timeout
    snapshot = scan(ifname, scan_timeout)
    _configure_soem()
    master = _open(ifname)
    try:
        while True:
            found = master.config_init()
            why = _fits(master, snapshot) if found > 0 else "no slave answered SOEM"
            if not why:
                return master, _serials_from_objects(master, snapshot)
            if time.monotonic() >= deadline:
                raise SoemError(f"{ifname}: SOEM's enumeration did not match the bus within {scan_timeout:g} s ({why})")
    except BaseException:
        master.close()
        raise


@dataclass
class JointIO:
    """This cycle's joints as the process data brought them."""

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    fresh: bool = False  # False when this cycle's frame did not come back whole


#: the drives' process-data watchdog: with no outputs for this long a drive holds on its own
WATCHDOG_MS = 50
#: cycles a start gives the CiA 402 drives to reach "switched on"
ENABLE_CYCLES = 200

#: the start's burst of process data locks every DC slave to the reference within LOCK_NS, or fails after LOCK_S
LOCK_NS, LOCK_S, LOCK_BATCH = 100, 2.0, 20
U64 = 1 << 64  # DC times are 64-bit

#: configdc done again when its latching frame or the reference's offset was lost, this many times at most
CONFIG_DC_TRIES = 3

#: a state request sent again when no slave took it and none says why (its frame was lost)
STATE_REQUESTS = 3

#: what the catalog expects of a CiA 402 drive: its units and how it holds (None: not described)
DriveExpectation = Callable[[SlaveRecord], "drive.Expected | None"]


#: the most bytes an SDO upload takes (SOEM wants the buffer before it knows the object's size)
UPLOAD_BUFFER = 65536


def sdo_access(slave, tries: int = 3) -> tuple[cia402.Read, cia402.Write]:
    """(read, write) of one slave's objects through SOEM: an abort raises ObjectError with
    its code; a transfer whose frames were lost is tried again with the next mailbox counter."""
    import pysoem

    def again(call):
        for attempt in range(1, tries + 1):
            try:
                return call()
            except pysoem.SdoError as e:
                raise ObjectError(e.abort_code) from None
            except (pysoem.MailboxError, pysoem.PacketError, pysoem.WkcError) as e:
                if attempt == tries:
                    raise SoemError(f"no valid answer from the slave's mailbox in {tries} tries "
                                    f"({type(e).__name__}: {e})") from None

    return (lambda index, sub: again(lambda: slave.sdo_read(index, sub, UPLOAD_BUFFER)),
            lambda index, sub, data: again(lambda: slave.sdo_write(index, sub, data)))


def _serials_from_objects(master, snapshot: BusSnapshot) -> BusSnapshot:
    """A slave whose SII serial is 0 (many commercial drives) gives its unit's in 0x1018:04;
    one that has none there either runs as a unit without identity (`unit_serial`)."""
    slaves = []
    for position, (s, rec) in enumerate(zip(master.slaves, snapshot.slaves), start=1):
        if rec.serial == 0:
            serial = 0
            if "CoE" in mailbox_protocols(s):
                read, _ = sdo_access(s)
                try:
                    serial = int.from_bytes(read(IDENTITY, IDENTITY_SERIAL)[:4], "little")
                except ObjectError:  # it has no such object
                    pass
            rec = rec.model_copy(update={"serial": unit_serial(serial, position)})
        slaves.append(rec)
    return BusSnapshot(slaves=tuple(slaves))


def is_cia402(slave) -> bool:
    """Whether a slave is a CiA 402 drive: CoE in its SII, 402 in its device type (0x1000)."""
    if "CoE" not in mailbox_protocols(slave):
        return False
    read, _ = sdo_access(slave)
    try:
        return int.from_bytes(read(cia402.DEVICE_TYPE, 0)[:4], "little") & 0xFFFF == cia402.PROFILE
    except (ObjectError, SoemError):
        return False


def map_process_data(master, warn: Callable[[str], None], reclock: Callable[[], object] | None = None) -> None:
    """SOEM's config_map. A slave that advertises SDO complete access and answers it wrongly
    (an unexpected frame: a packet error) or refuses it (abort 0x06010000) is mapped again
    with single-subindex access, and `warn` says so. Other mailbox errors raise ConfigMapError.
    (SOEM takes the SII of the first slave of an identity for all of them: units of one
    product and revision share the fault.) The first try can take seconds of mailbox
    timeouts: `reclock` sets the distributed clocks, already configured, anew after it."""
    pysoem = _pysoem()
    try:
        master.config_map()
        return
    except pysoem.ConfigMapError as e:
        errors = e.error_list
    why = {}
    for err in errors:
        if isinstance(err, pysoem.PacketError):
            why.setdefault(err.slave_pos, "with an unexpected frame")
        elif isinstance(err, pysoem.SdoError) and err.abort_code == UNSUPPORTED_ACCESS:
            why.setdefault(err.slave_pos, f"with abort 0x{UNSUPPORTED_ACCESS:08X} ({err.desc})")
        else:
            raise pysoem.ConfigMapError(errors)
    for position, how in sorted(why.items()):
        slave = master.slaves[position - 1]
        slave._disable_complete_access()
        warn(f"slave {position} ({slave.name}) advertises SDO complete access and answers it {how}: "
             "its mapping is read one subindex at a time")
    master.config_map()
    if reclock is not None:
        reclock()  # the crystals drifted apart while it waited


def dc_slaves(master) -> list[int]:
    """Indices of the slaves whose ESC has distributed clocks (register 0x0008); the first is
    the reference clock."""
    return [i for i, s in enumerate(master.slaves)
            if read_register(s, R.FEATURES, "<H")[0] & R.DC_SUPPORTED]


def sync_errors(master, slaves: list[int]) -> dict[int, int]:
    """|system time − the reference's| (ns, 0x092C) of each DC slave but the reference, by index."""
    out = {}
    for i in slaves[1:]:
        out[i] = abs(dc.difference_ns(read_register(master.slaves[i], R.DC_SYSTEM_TIME_DIFFERENCE, "<I")[0]))
    return out


def configure_clocks(master, slaves: list[int], snapshot: BusSnapshot, ifname: str) -> bool:
    """Distributed clocks on the DC slaves `slaves` of the bus `snapshot` shows: SOEM's
    configdc latches every receive time with one frame and sets a first offset and delay;
    both are then measured again here from what the slaves latched, each register read until
    it answers. False: no DC on this bus.

    SOEM does not check its datagrams' answers: a lost one leaves an offset or a delay made
    of another slave's reading, seconds off, which no clock's loop can slew away, while 0x092C
    reads 0 once it has locked to the wrong time. The offsets: configdc gives each slave the
    master's time less its receive time at the processing unit (0x0918), so the offsets that
    disagree with the most common sum are written again from their own latched time. The
    delays come from the port receive times (`dc.propagation_delays`), and each offset is
    moved by its delay, as other masters set it: the clock is then ahead of the frame by the
    time the frame took to reach it, which the loop would otherwise take long to remove. Done
    just before the lock: the crystals drift apart from then on."""
    from ...topology import reconstruct

    if not slaves:
        return False
    for attempt in range(1, CONFIG_DC_TRIES + 1):
        before = {i: read_register(master.slaves[i], R.DC_RECEIVE_TIME_PU, "<Q")[0] for i in slaves}
        if not master.config_dc():
            return False
        latched = {i: read_register(master.slaves[i], R.DC_RECEIVE_TIME_PU, "<Q")[0] for i in slaves}
        offsets = {i: read_register(master.slaves[i], R.DC_SYSTEM_TIME_OFFSET, "<Q")[0] for i in slaves}
        sums = {i: (latched[i] + offsets[i]) % U64 for i in slaves}
        common = Counter(sums.values()).most_common(1)[0][0]
        stale = [i for i in slaves if latched[i] == before[i]]
        if not stale and sums[slaves[0]] == common:
            break
        if attempt == CONFIG_DC_TRIES:
            if stale:
                raise SoemError(f"{ifname}: slave {stale[0] + 1} ({master.slaves[stale[0]].name}): no frame latched its receive "
                                f"times (0x0900) in {CONFIG_DC_TRIES} tries of configdc: frames are being lost")
            raise EnumerationMisread(f"{ifname}: slave {slaves[0] + 1} ({master.slaves[slaves[0]].name}), the reference clock: "
                                     f"configdc left its offset (0x0920) apart from its latched receive time (0x0918) "
                                     f"{CONFIG_DC_TRIES} times", "SOEM's reading of its features (0x0008) was lost: "
                                     "SOEM takes it for a slave without a clock")
        log.warning("%s: configdc's frames were lost (%s): configuring again", ifname,
                    "a latch of the receive times" if stale else "the reference clock's offset")
    nodes = reconstruct(snapshot).nodes
    delays = dc.propagation_delays(
        slaves[0] + 1, {n.position: (n.parent, n.parent_port) for n in nodes if n.parent},
        {n.position: n.open_ports for n in nodes},
        {i + 1: read_register(master.slaves[i], R.DC_RECEIVE_TIME, "<4I") for i in slaves})
    for i in slaves:
        if sums[i] != common:
            log.warning("%s: slave %d (%s): configdc set its clock's offset (0x0920) apart from its latched receive "
                        "time (0x0918), a frame lost: set again", ifname, i + 1, master.slaves[i].name)
        delay = delays.get(i + 1)
        if delay is None:  # behind a slave without a clock: SOEM's figure stands
            delay = read_register(master.slaves[i], R.DC_SYSTEM_TIME_DELAY, "<I")[0]
        else:
            _again(lambda: master.slaves[i]._fpwr(R.DC_SYSTEM_TIME_DELAY, struct.pack("<I", delay)))
        _again(lambda: master.slaves[i]._fpwr(R.DC_SYSTEM_TIME_OFFSET, struct.pack("<Q", (common - latched[i] + delay) % U64)))
        # the time control loop reset (its filter may hold a rate from an earlier time base),
        # as the ESC datasheets' start-up sequence has it: its own speed counter written back
        speed = _again(lambda: master.slaves[i]._fprd(R.DC_SPEED_COUNTER_START, 2))
        _again(lambda: master.slaves[i]._fpwr(R.DC_SPEED_COUNTER_START, speed))
    return True


def lock_clocks(master, slaves: list[int], timeout_us: int, ifname: str) -> int:
    """The burst after configdc, in SAFE-OP before any drive is enabled: process data (each
    frame carries the reference clock's time to the others) until every DC slave follows the
    reference within LOCK_NS, their control loops having taken the drift out. Returns the
    largest difference; raises SoemError naming the slave that does not lock in LOCK_S."""
    deadline = time.monotonic() + LOCK_S
    while True:
        for _ in range(LOCK_BATCH):
            master.send_processdata()
            master.receive_processdata(timeout_us)
        errors = sync_errors(master, slaves)
        worst = max(errors, key=errors.get, default=None)
        if worst is None or errors[worst] <= LOCK_NS:
            return errors.get(worst, 0)
        if time.monotonic() >= deadline:
            raise SoemError(f"{ifname}: slave {worst + 1} ({master.slaves[worst].name}): its distributed clock did not "
                            f"lock to the reference within {LOCK_S:g} s (system-time difference {errors[worst]} ns, 0x092C)")


class SoemBackend:
    """A runtime backend on SOEM: process data in OP (torque out; position, velocity,
    torque in), the bus watched through each slave's DL status, re-enumerated on a change.

    `snapshot()` may run in another thread than the loop (as SOEM's own examples check the
    bus beside the process data): while it re-enumerates, the loop's cycles find the master
    busy, send nothing and get states marked stale, and the drives hold on their own."""

    def __init__(self, ifname: str, *, cycle_timeout_us: int = 2000, scan_timeout: float = 10.0,
                 expect: DriveExpectation | None = None, trust_catalog: bool = False,
                 watchdog_ms: float = WATCHDOG_MS, period_s: float = 1e-3,
                 tools: Callable[[SlaveRecord], object | None] | None = None) -> None:
        """`expect`: what the catalog says of each CiA 402 drive; `tools`: of each acting
        tool (bus.master.tool.tool_expectation), whose outputs then say "open" from the start."""
        self.ifname = ifname
        self.watchdog_ms = watchdog_ms
        self.period_ns = round(period_s * 1e9)  # the loop's period: SYNC0's cycle
        self.dc = False  # distributed clocks run on this bus
        self.dc_sync_error_ns: int | None = None  # the largest system-time difference at the last poll
        self.pace_offset_s = 0.0  # what the loop adds to its next start to stay at its phase of SYNC0
        self.phase: dc.PhaseLock | None = None
        self.expect = expect  # the catalog's units for the CiA 402 drives (None: the drives' own)
        self.expect_tool = tools
        self._tools: dict[int, ToolIO] = {}  # the tools on the bus, by unit serial (`_find_tools`)
        self.trust_catalog = trust_catalog
        self._warned: set[str] = set()
        self.timeout = cycle_timeout_us
        self.scan_timeout = scan_timeout
        self.master = None
        self._busy = threading.RLock()  # held while the bus is enumerated again
        self._failed = False
        self._armed = False  # the drives' process-data watchdogs are on
        self._arming = 0  # how many of them are on so far (in ring order)
        self._coe: list = []  # (ring position, slave) whose mailboxes are read for emergencies
        self._emergency: list[str] = []
        try:
            self._start()
        except SoemError:
            self._close()  # nothing left half-configured: the slaves back in INIT
            raise

    def _start(self) -> None:
        with self._busy:
            try:
                for attempt in range(1, ENUMERATIONS + 1):
                    try:
                        self._enumerate()
                        return
                    except EnumerationMisread as e:
                        if attempt == ENUMERATIONS:
                            raise SoemError(f"{e} ({ENUMERATIONS} enumerations read it so)") from None
                        self._warn(f"{e}: {e.lost}; enumerating again")
            except SoemError:
                raise
            except Exception as e:  # pysoem's own types (a frame lost or late): the runtime holds and tries again
                raise SoemError(f"{self.ifname}: enumeration failed: {type(e).__name__} {e}".rstrip()) from None

    def _enumerate(self) -> None:
        if self.master is not None:
            self.master.close()
            self.master, self.drives, self.joints, self.positions = None, [], [], []
        # the snapshot comes from the very enumeration whose process data is mapped below
        self.master, self._snapshot = _open_enumerated(self.ifname, self.scan_timeout)
        master = self.master
        for rec, s in zip(self._snapshot.slaves, master.slaves):
            if is_anonymous(rec.serial):
                self._warn(f"{self.ifname}: slave {rec.position} ({s.name}) has no unit serial (0 in its SII and in "
                           "0x1018:04): it runs as a unit without identity, and the module store keeps nothing of it")
        self._dc_slaves = dc_slaves(master)
        self._sync0: list[int] = []  # slaves whose sync managers run on SYNC0
        joints = self._set_up_drives()  # in PRE-OP, before SOEM reads the mappings
        self._configure_clocks()
        map_process_data(master, lambda text: self._warn(f"{self.ifname}: {text}"),
                         (lambda: configure_clocks(master, self._dc_slaves, self._snapshot, self.ifname)) if self.dc else None)
        out_size, in_size = struct.calcsize(OUTPUT_FORMAT), struct.calcsize(INPUT_FORMAT)
        drives = []
        for i, s in enumerate(master.slaves):
            joint = joints.get(i)
            if joint is not None and (len(s.output), len(s.input)) != (joint.setup.outputs.size, joint.setup.inputs.size):
                raise EnumerationMisread(f"{self.ifname}: slave {i + 1} ({s.name}): SOEM mapped {len(s.output)} output "
                                         f"and {len(s.input)} input bytes, its mapping has {joint.setup.outputs.size} and "
                                         f"{joint.setup.inputs.size}",
                                         "SOEM's reading of the PDO assignment (0x1C12/0x1C13) lost a mailbox answer")
            if joint is not None or (len(s.output) >= out_size and len(s.input) >= in_size):
                drives.append(i)
        self.drives = [master.slaves[i] for i in drives]
        self._tools = self._find_tools(drives)
        self.joints = [joints.get(i) for i in drives]  # a CiA 402 drive's side of the master, or None
        self.positions = [i + 1 for i in drives]
        self.serials = tuple(self._snapshot.slaves[i].serial for i in drives)
        # every slave's mailbox is read at each poll (SOEM sends nothing for a slave without one)
        self._coe = list(enumerate(master.slaves, start=1))
        self._emergency: list[str] = []  # what the slaves reported since the last poll
        for pos, s in self._coe:
            s.add_emergency_callback(lambda e, pos=pos, name=s.name: self._emergency.append(
                f"slave {pos} ({name}) sent an emergency: {emergency_text(e.error_code, e.error_reg)}; "
                f"data {e.b1:02X} {e.w1:04X} {e.w2:04X}"))
        for s in self.drives:  # off until the first torque (`write`): a loop not yet cycling trips nothing
            _again(lambda: s.set_watchdog("processdata", 0))
        self._armed, self._arming = not self.drives, 0
        # the first outputs a drive sees in OP ask it to hold, until a controller takes it
        self.write(np.zeros(len(self.drives)), np.ones(len(self.drives), dtype=bool))
        self._go(4, "SAFE-OP")
        master.send_processdata()
        master.receive_processdata(self.timeout)
        self._lock_clocks()
        self._go(8, "OP")
        self.expected_wkc = master.expected_wkc
        self.wkc_errors = 0  # frames back with a wrong working counter
        self.lost_frames = 0  # frames not back within the cycle timeout
        self._poll = Poll(self._reads())
        self._dl = _links(self._poll.sweep(at_once=True)[:len(master.slaves)])
        self._unreadable = 0  # bus polls in a row whose DL status could not be read
        n = len(self.drives)
        self._state = JointIO(np.zeros(n), np.zeros(n), np.zeros(n))
        for _ in range(3):  # the joints' first reading, before anyone controls them
            self.advance()
        self._enable()

    def _configure_clocks(self) -> None:
        """Distributed clocks where the slaves have them (see `configure_clocks`; each
        process-data frame then carries the reference clock's time to the others), SYNC0 on
        the drives set up for it. Without them, free run."""
        self.dc = configure_clocks(self.master, self._dc_slaves, self._snapshot, self.ifname)
        self.phase = dc.PhaseLock(self.period_ns) if self.dc else None
        self.dc_sync_error_ns = None
        if not self.dc:
            for i in self._sync0:  # set up for SYNC0 before SOEM found no clock: back to free run
                dc.select_free_run(sdo_access(self.master.slaves[i])[1])
            self._sync0 = []
            self._warn(f"{self.ifname}: no slave supports distributed clocks: the bus runs in free run")
        for i in self._sync0:
            _again(lambda: self.master.slaves[i].dc_sync(True, self.period_ns))

    def _lock_clocks(self) -> None:
        if self.dc:
            self.dc_sync_error_ns = lock_clocks(self.master, self._dc_slaves, self.timeout, self.ifname)

    def _set_up_drives(self) -> dict[int, drive.Cia402Joint]:
        """Every CiA 402 drive mapped through SDOs for torque control, by slave index; its units
        checked against the catalog's. Raises SoemError naming the slave and the object."""
        joints = {}
        self._go(2, "PRE-OP")  # config_init asked for it once: a lost request leaves a slave in INIT
        for i, s in enumerate(self.master.slaves):
            if not is_cia402(s):
                continue
            where = f"{self.ifname}: slave {i + 1} ({s.name})"
            expected = self.expect(self._snapshot.slaves[i]) if self.expect is not None else None
            read, write = sdo_access(s)
            expected = expected or drive.Expected()
            try:
                setup = drive.set_up(read, write, csp_hold=expected.hold == "csp",
                                      extra_rx=tuple(e for _, e, _ in expected.outputs),
                                      extra_tx=tuple(e for _, e in expected.inputs))
            except (drive.DriveSetupError, SoemError) as e:
                raise SoemError(f"{where}: {e}") from None
            scaling = setup.scaling
            if expected.scaling is not None and (differ := setup.scaling.disagreements(expected.scaling)):
                use = "the description's (--trust-catalog)" if self.trust_catalog else "the drive's"
                self._warn(f"{where}: the drive's units disagree with its description: {'; '.join(differ)}; "
                           f"using {use}")
                scaling = expected.scaling if self.trust_catalog else setup.scaling
            if setup.mapped == "fixed":
                self._warn(f"{where}: a fixed PDO mapping, used as it is")
            if i in self._dc_slaves and dc.supports_sync0(read):
                try:
                    dc.select_sync0(read, write, self.period_ns)
                except (ValueError, ObjectError, SoemError) as e:
                    raise SoemError(f"{where}: cannot synchronise it on SYNC0: {e}") from None
                self._sync0.append(i)
            joints[i] = drive.Cia402Joint(setup, scaling, expected.hold, expected.inputs, expected.outputs)
        return joints

    def _warn(self, text: str) -> None:
        """Said once per text (a re-enumeration finds the same)."""
        if text not in self._warned:
            self._warned.add(text)
            log.warning(text)

    def _enable(self) -> None:
        """Walk the CiA 402 drives to "switched on" within ENABLE_CYCLES cycles (shutdown, switch
        on; a fault reset first where one is in fault): the first torque enables them."""
        n = len(self.drives)
        for _ in range(ENABLE_CYCLES):
            ready = [j is None or j.state in (cia402.SWITCHED_ON, cia402.ENABLED) for j in self.joints]
            stuck = [(p, s, j.stuck()) for p, s, j in zip(self.positions, self.drives, self.joints) if j is not None and j.stuck()]
            if all(ready) or stuck:
                break
            self.write(np.zeros(n), np.ones(n, dtype=bool))
            self.advance()
        else:
            stuck = [(p, s, f'the drive did not reach "switched on" (it is {j.describe()})')
                     for p, s, j, ok in zip(self.positions, self.drives, self.joints, ready) if not ok]
        if stuck:
            raise SoemError(f"{self.ifname}: " + "; ".join(f"slave {p} ({s.name}): {why}" for p, s, why in stuck))

    def _go(self, state: int, name: str) -> None:
        """All slaves to `state`, the request sent again while every slave that is not there
        stays where it was without an error (the request's frame was lost); an error is named."""
        master = self.master
        for _ in range(STATE_REQUESTS):
            master.state = state
            master.write_state()
            if master.state_check(state, 200_000) == state:
                return
            for _ in range(3):  # SOEM sends it once: a lost or late frame reads every state as 0
                master.read_state()
                if any(s.state & 0x0F for s in master.slaves):
                    break
            else:
                raise SoemError(f"{self.ifname}: slaves did not reach {name}, and their states could not be read "
                                "(no answer to three state reads)")
            behind = [(i, s) for i, s in enumerate(master.slaves, start=1) if s.state & 0x0F != state]
            if any(s.state & R.AL_ERROR or s.al_status for _, s in behind):
                break
        stuck = [f"slave {i} ({s.name}) in {STATE_NAMES.get(s.state & 0x0F, s.state)}, AL status code 0x{s.al_status:04X}"
                 f" ({_pysoem().al_status_code_to_string(s.al_status)})" for i, s in behind]
        raise SoemError(f"{self.ifname}: slaves did not reach {name}: " + "; ".join(stuck))

    # Backend protocol --------------------------------------------------------------------
    def snapshot(self) -> BusSnapshot:
        """The last full reading, refreshed when any slave's DL status changed (a link came or
        went) or could not be read three polls in a row (a slave vanished). The registers are
        read one datagram per process-data cycle (`bus.poll`), so a look at the bus never
        stops the process data."""
        if self._failed:  # the last enumeration did not get the bus to OP: try again
            self._restart()
            return self._snapshot
        n = len(self.master.slaves)
        found = self._poll.sweep()
        status, errors = found[:n], found[n + len(self._coe):]
        now = _links(status)
        changed = any(a is not None and a != b for a, b in zip(now, self._dl))
        self._unreadable = self._unreadable + 1 if None in now else 0
        fallen = self._fallen(status)
        # a slave that does not answer while the process data is short of it has lost its
        # address (power-cycled, or reset by a unit inserted before it): read the bus again now;
        # one that does not answer while the process data is whole: after three polls
        if (changed or (self._unreadable and not self._state.fresh) or self._unreadable >= 3
                or fallen is None):  # (None: a slave below SAFE-OP, which only a new set-up brings back)
            self._restart()  # the slaves are set up afresh: what they reported before is moot
            return self._snapshot
        problems = self._emergencies() + self._drive_problems() + fallen
        if problems:
            raise BusFault("; ".join(problems))
        if self.dc and None not in errors:  # (None: a lost frame: the figure waits for the next poll)
            self.dc_sync_error_ns = max(errors, default=0)
        return self._snapshot

    def _reads(self) -> list[Callable[[], object]]:
        """What a poll reads, one datagram each: every slave's DL status to AL status code,
        every mailbox's full flag (and the mailbox when it is full), every DC slave's sync
        error (the reference's own is not a difference)."""
        master = self.master
        status = [lambda s=s: s._fprd(R.DL_STATUS, STATUS_SPAN) for s in master.slaves]
        mailboxes = [lambda s=s: self._read_mailbox(s) for _, s in self._coe]
        clocks = [lambda s=master.slaves[i]: abs(dc.difference_ns(struct.unpack(
                  "<I", s._fprd(R.DC_SYSTEM_TIME_DIFFERENCE, 4))[0])) for i in self._dc_slaves[1:]] if self.dc else []
        return status + mailboxes + clocks

    @staticmethod
    def _read_mailbox(s) -> bool:
        """Only a full read mailbox is read (SOEM's receive waits out its timeout on an empty
        one); an emergency in it reaches the callback set at the enumeration."""
        full = bool(s._fprd(R.SM0 + R.SM_LENGTH + R.SM_STATUS, 1)[0] & R.SM_MAILBOX_FULL)
        if full:
            s.mbx_receive()
        return full

    def _fallen(self, status: list) -> list[str] | None:
        """The slaves that left OP, each told to come back: one in SAFE-OP with an error (its
        process-data watchdog ran out, say) is acknowledged and asked for OP, as SOEM's own
        examples do. None when one fell below SAFE-OP (its set-up is gone)."""
        out = []
        for i, (s, r) in enumerate(zip(self.master.slaves, status), start=1):
            if r is None:
                continue
            state, code = r[AL_AT], struct.unpack_from("<H", r, AL_CODE_AT)[0]
            if state & 0x0F == R.AL_OP:
                continue
            if state & 0x0F != R.AL_SAFEOP:
                return None
            for position, j in zip(self.positions, self.joints):
                if position == i and j is not None:
                    j.resets = 0  # the fault resets sent meanwhile went to a slave out of OP
            try:
                if state & R.AL_ERROR:
                    s.state = R.AL_SAFEOP | R.AL_ACKNOWLEDGE
                    s.write_state()
                s.state = R.AL_OP
                s.write_state()
            except Exception:  # a lost frame: asked again at the next poll
                pass
            error = (f"+ERROR, AL status code 0x{code:04X} ({_pysoem().al_status_code_to_string(code)})"
                     if state & R.AL_ERROR else "")
            out.append(f"slave {i} ({s.name}) fell to SAFE-OP{error}; "
                       f"{'acknowledged and ' if error else ''}asked for OP again")
        return out

    def _drive_problems(self) -> list[str]:
        """CiA 402 drives that left "operation enabled" since the last poll, or stay in fault."""
        out = []
        for position, s, j in zip(self.positions, self.drives, self.joints):
            why = j.dropped or j.stuck() if j is not None else ""
            if why:
                out.append(f"slave {position} ({s.name}): {why}")
                j.dropped = ""
        return out

    def _emergencies(self) -> list[str]:
        """What the slaves reported since the last poll (read from their mailboxes by it)."""
        reported, self._emergency[:] = list(self._emergency), []
        return reported

    def _restart(self) -> None:
        self._failed = True
        self._start()
        self._failed = False

    def drive_inputs(self) -> dict[int, dict[str, int]]:
        """The inputs each CiA 402 drive's description asked for beyond the needed ones, by unit
        serial, as the last process data brought them (raw values in the object's type)."""
        return {serial: dict(j.extras) for serial, j in zip(self.serials, self.joints) if j is not None and j.extras}

    def read(self) -> JointIO:
        """This cycle's joints (stale while the bus is enumerated again)."""
        return self._state

    def _find_tools(self, drives: list[int]) -> dict[int, ToolIO]:
        """The tools among the slaves with process data that are no drives, by unit serial,
        each kept at the command it had (open, for one just found); a tool whose mapping is
        not what its catalog actuation lays out is named."""
        found = {}
        for i, s in enumerate(self.master.slaves):
            rec = self._snapshot.slaves[i]
            actuation = self.expect_tool(rec) if self.expect_tool is not None and i not in drives else None
            if actuation is None:
                continue
            outputs, inputs = map(entry_bytes, tool_entries(actuation))
            if (len(s.output), len(s.input)) != (outputs, inputs):
                raise SoemError(f"{self.ifname}: slave {i + 1} ({s.name}): SOEM mapped {len(s.output)} output and "
                                f"{len(s.input)} input bytes; its catalog actuation lays out {outputs} and {inputs}")
            before = self._tools.get(rec.serial)
            found[rec.serial] = ToolIO(actuation, before.command if before else actuation.stroke, slave=s)
        return found

    def actuate(self, serial: int, width: float) -> None:
        """A tool's command (m), written into its process data from the next cycle on;
        refused for a unit that is no tool of this bus."""
        with self._busy:
            io = self._tools.get(serial)
            if io is None:
                raise PlugworkError(f"{self.ifname}: unit {serial} is no tool on this bus (its tools: "
                                    f"{', '.join(map(str, self._tools)) or 'none'})")
            io.command = width

    def tools(self) -> dict[int, ToolReading]:
        """What each tool the catalog names on this bus reports, by unit serial."""
        return {serial: io.reading() for serial, io in self._tools.items()}

    def write(self, tau: np.ndarray, hold: np.ndarray | None = None) -> None:
        """Torque references; where `hold` is set, the halt bit instead (the drive holds itself)."""
        if not self._busy.acquire(blocking=False):
            return  # being enumerated again: nothing goes out
        try:
            if not self._armed and (hold is None or not hold.all()):
                self._arm_next()
                if not self._armed:  # no torque before every watchdog is on: each drive holds itself
                    hold = np.ones(len(self.drives), dtype=bool)
            for k, (s, j, t) in enumerate(zip(self.drives, self.joints, tau)):
                halt = hold is not None and bool(hold[k])
                s.output = (j.outputs(float(t), halt) if j is not None else
                            struct.pack(OUTPUT_FORMAT, 0.0 if halt else float(t), CONTROLWORD_HALT if halt else 0))
            for io in self._tools.values():
                io.slave.output = io.output()
        finally:
            self._busy.release()

    def _arm_next(self) -> None:
        """The next drive's process-data watchdog on, before the first torque goes out: from
        then on a master that stops sending for longer takes the slave to SAFE-OP (0x001B), and
        its drive holds on its own. One drive a cycle, tried once: the process data flows
        between two (a watchdog just armed must not run out while the next ones are set, each a
        read and a write of registers), and a frame a busy machine lost costs this cycle, not
        the loop (the same drive is tried again in the next)."""
        try:
            self.drives[self._arming].set_watchdog("processdata", self.watchdog_ms)
        except Exception:  # pysoem raises its own types for a missing working counter
            return
        self._arming += 1
        self._armed = self._arming == len(self.drives)

    def advance(self) -> None:
        """One process-data cycle: send the torques, take the joint states."""
        if not self._busy.acquire(blocking=False):
            self._state.fresh = False
            return
        try:
            self._exchange()
        finally:
            self._busy.release()

    def _exchange(self) -> None:
        if self.master is None:  # the last enumeration failed: no process data until one works
            self._state.fresh = False
            return
        self.master.send_processdata()
        wkc = self.master.receive_processdata(self.timeout)
        self._poll.step()  # one datagram of a poll asked for: never more than one a cycle
        self._state.fresh = wkc == self.expected_wkc
        if self.phase is not None and wkc > 0:  # the frame brought the reference clock's time back
            self.pace_offset_s = self.phase.update(self.master.dc_time)
        if not self._state.fresh:  # the last joint states stay, marked stale: the runtime holds
            if wkc < 0:
                self.lost_frames += 1
            else:
                self.wkc_errors += 1
            return
        for i, (s, j) in enumerate(zip(self.drives, self.joints)):
            self._state.q[i], self._state.v[i], self._state.tau[i] = (
                j.inputs(s.input) if j is not None else struct.unpack_from(INPUT_FORMAT, s.input))
        for io in self._tools.values():
            io.read(io.slave.input)

    def close(self) -> None:
        """Take the slaves back to INIT and close the master."""
        with self._busy:
            self._close()

    def _close(self) -> None:
        if self.master is not None:
            self.master.state = 1
            self.master.write_state()
            self.master.close()
            self.master = None


def catalog_backend(ifname: str, catalog, **kw) -> SoemBackend:
    """A SOEM backend that knows from the catalog what it must of the slaves it finds: each
    CiA 402 drive's units and each tool's actuation."""
    return SoemBackend(ifname, expect=drive.cia402_expectation(catalog), tools=tool_expectation(catalog), **kw)


def measure_roundtrip(backend: SoemBackend, cycles: int) -> np.ndarray:
    """Seconds per process-data exchange, `cycles` times."""
    out = np.empty(cycles)
    clock = time.perf_counter
    for k in range(cycles):
        t0 = clock()
        backend.advance()
        out[k] = clock() - t0
    return out


def measure_config_init(ifname: str, times: int) -> np.ndarray:
    """Seconds of SOEM's enumeration (`config_init`) alone, `times` times on one open master:
    the master's opening and plugwork's own register reads are not in it."""
    _configure_soem()
    master = _open(ifname)
    out = np.empty(times)
    try:
        for k in range(times):
            t0 = time.perf_counter()
            found = master.config_init()
            out[k] = time.perf_counter() - t0
            if found <= 0:
                raise SoemError(f"{ifname}: no slave answered SOEM's enumeration")
    finally:
        master.close()
    return out
