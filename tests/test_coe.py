"""The CoE mailbox of an emulated module: its SDO server spoken to in the standard's frames
(ETG.1000.6), through the ESC's sync managers as a master reaches them, and by SOEM."""

from __future__ import annotations

import struct

import pytest

from plugwork.bus.standard import registers as R
from plugwork.bus.slave.coe import MAILBOX_HEADER, SdoServer
from plugwork.bus.slave.esc import Esc, SiiIdentity
from plugwork.app.netns import emulated_link, skip_reason
from plugwork.bus.standard.objects import module_objects

SERIAL = 4242


def objects():
    return module_objects(0x00000ABC, 0x02010301, 1, SERIAL, "base_single")


class Client:
    """An SDO client written from ETG.1000.6 (a test's own, not plugwork's master)."""

    def __init__(self, send) -> None:
        self.send, self.counter = send, 0

    def request(self, sdo: bytes) -> bytes:
        self.counter = self.counter % 7 + 1
        body = struct.pack("<H", 0x2 << 12) + sdo
        reply = self.send(MAILBOX_HEADER.pack(len(body), 0, 0, 0x03 | self.counter << 4) + body.ljust(10, b"\0"))
        length, _, _, kind = MAILBOX_HEADER.unpack_from(reply)
        service, body = struct.unpack_from("<H", reply, 6)[0] >> 12, reply[8 : 6 + length]
        # a response is service 3; an abort is an "Abort SDO Transfer Request", service 2
        assert kind & 0x0F == 0x03 and service == (0x2 if body[0] == 0x80 else 0x3), (kind, service, body[0])
        return body

    def upload(self, index: int, sub: int) -> bytes:
        r = self.request(struct.pack("<BHBI", 0x40, index, sub, 0))
        command = r[0]
        if command == 0x80:
            raise AbortError(struct.unpack_from("<I", r, 4)[0])
        if command & 0x02:  # expedited
            return r[4 : 4 + 4 - ((command >> 2) & 3)]
        size = struct.unpack_from("<I", r, 4)[0]
        data, toggle = bytearray(r[8:]), 0
        while len(data) < size:
            seg = self.request(struct.pack("<B", 0x60 | toggle) + bytes(7))
            assert seg[0] & 0xE0 == 0x00 and seg[0] & 0x10 == toggle, seg[0]
            chunk = seg[1:]
            if seg[0] & 0x01 and len(chunk) == 7:
                chunk = chunk[: 7 - ((seg[0] >> 1) & 7)]
            data += chunk
            toggle ^= 0x10
        return bytes(data[:size])

    def download(self, index: int, sub: int, data: bytes, room: int = 112, toggles=None) -> None:
        if len(data) <= 4:
            r = self.request(struct.pack("<BHB", 0x23 | ((4 - len(data)) << 2), index, sub) + data.ljust(4, b"\0"))
        else:
            r = self.request(struct.pack("<BHBI", 0x21, index, sub, len(data)) + data[:room])
            data, toggle, k = data[room:], 0, 0
            while data and r[0] != 0x80:
                chunk, data = data[:room + 7], data[room + 7:]
                t = toggle if toggles is None else toggles[k]
                pad = max(0, 7 - len(chunk))
                r = self.request(bytes([t | (pad << 1) | int(not data)]) + chunk.ljust(7, b"\0"))
                toggle, k = toggle ^ 0x10, k + 1
        if r[0] == 0x80:
            raise AbortError(struct.unpack_from("<I", r, 4)[0])


class AbortError(Exception):
    def __init__(self, code: int) -> None:
        super().__init__(f"0x{code:08X}")
        self.code = code


def test_sdo_transfers_of_every_kind():
    server = SdoServer(objects(), R.MAILBOX_SIZE)
    sdo = Client(server.handle)
    assert struct.unpack("<I", sdo.upload(0x1018, 4))[0] == SERIAL  # expedited
    assert sdo.upload(0x1018, 0) == b"\x04"
    assert sdo.upload(0x1008, 0) == b"base_single"  # normal: size indicated, in one mailbox
    assert sdo.upload(0x2000, 0) == b""  # empty: a normal upload of size 0 (expedited carries 1-4 bytes)
    notes = ("calibrated 2026-12-01; harmonic drive replaced; " * 8).encode()
    assert len(notes) > 300
    sdo.download(0x2000, 0, notes)  # segmented download, toggle alternating
    assert sdo.upload(0x2000, 0) == notes  # segmented upload
    for index, sub, data, code in (
        (0x6060, 0, b"\x0a", 0x06020000),  # no such object
        (0x1018, 9, b"\x00", 0x06090011),  # no such subindex
        (0x1018, 1, b"\x01\x00\x00\x00", 0x06010002),  # read-only
        (0x2000, 0, b"x" * 600, 0x06070012),  # too long for the object
    ):
        with pytest.raises(AbortError) as e:
            sdo.download(index, sub, data)
        assert e.value.code == code, (index, sub)
    with pytest.raises(AbortError) as e:
        sdo.upload(0x1017, 0)
    assert e.value.code == 0x06020000
    with pytest.raises(AbortError) as e:  # a segment with the toggle bit not alternated
        sdo.download(0x2000, 0, b"y" * 300, toggles=[0x00, 0x00, 0x00])
    assert e.value.code == 0x05030000
    assert sdo.upload(0x2000, 0) == notes  # a refused download leaves the object as it was


def test_a_repeated_mailbox_counter_is_not_served_twice():
    server = SdoServer(objects(), R.MAILBOX_SIZE)
    body = struct.pack("<H", 0x2 << 12) + struct.pack("<BHBI", 0x40, 0x1018, 4, 0)
    request = MAILBOX_HEADER.pack(len(body), 0, 0, 0x03 | 3 << 4) + body
    assert server.handle(request) is not None
    assert server.handle(request) is None  # the master's retransmission of the same request


def test_the_mailbox_through_the_escs_sync_managers():
    """As a master reaches it: SM0/SM1 set up from the SII, a request written into SM0, the
    response polled in SM1's status and read; an empty read mailbox and a full write mailbox
    are not served; a repeat request brings the last response back."""
    esc = Esc((0, 1), SiiIdentity(0xABC, 0x02010301, 1, SERIAL, "base_single", mailbox=True))
    words = struct.unpack_from("<5H", esc.sii, 2 * R.SII_STD_RX_MAILBOX)
    assert words == (R.MAILBOX_OUT, R.MAILBOX_SIZE, R.MAILBOX_IN, R.MAILBOX_SIZE, 0x0004)  # CoE
    for k, (start, control) in enumerate(((R.MAILBOX_OUT, 0x26), (R.MAILBOX_IN, 0x22))):
        esc.write(R.SM0 + 8 * k, struct.pack("<HHBBBB", start, R.MAILBOX_SIZE, control, 0, 1, 0))
    esc.write(R.AL_CONTROL, b"\x02")  # PRE-OP: the mailbox works
    assert not esc.serves(R.MAILBOX_IN, R.MAILBOX_SIZE, write=False)  # nothing to read yet

    def send(mailbox: bytes) -> bytes:
        assert esc.serves(R.MAILBOX_OUT, R.MAILBOX_SIZE, write=True)
        esc.write(R.MAILBOX_OUT, mailbox.ljust(R.MAILBOX_SIZE, b"\0"))
        assert esc.read(R.SM0 + 13, 1)[0] & 0x08  # SM1 status: mailbox full
        return esc.read(R.MAILBOX_IN, R.MAILBOX_SIZE)

    sdo = Client(send)
    assert sdo.upload(0x1008, 0) == b"base_single"
    assert not esc.serves(R.MAILBOX_IN, R.MAILBOX_SIZE, write=False)  # read: empty again
    esc.write(R.SM0 + 14, bytes([esc.read(R.SM0 + 14, 1)[0] ^ R.SM_REPEAT]))  # repeat request
    assert esc.read(R.SM0 + 15, 1)[0] & R.SM_REPEAT == esc.read(R.SM0 + 14, 1)[0] & R.SM_REPEAT  # acknowledged
    again = esc.read(R.MAILBOX_IN, R.MAILBOX_SIZE)
    assert b"base_single" in again


soem = pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or "")
NOTES = "calibrated 2026-12-01 by the lab; harmonic drive of the yaw joint replaced, grease renewed; " * 4


@soem
def test_sdo_through_soem_against_the_emulator():
    """SOEM's mailbox against the emulated base: expedited, normal and segmented transfers,
    aborts named, a slave without a mailbox said so; then the same under 5 % frame loss."""
    from plugwork.bus.master.sdo import Bus, SdoError

    with emulated_link("--example", "arm4_pen") as link:
        with Bus(link.iface) as bus:
            info = bus.info()
            assert [s.mailbox for s in info] == [["CoE"]] + [[]] * 7 and info[0].state == "SAFE-OP"
            assert bus.upload(1, 0x1008, 0, "str") == "base_single"  # normal upload
            assert bus.upload(1, 0x1018, 4, "u32") == info[0].serial == 1001  # expedited
            bus.download(1, 0x2000, 0, NOTES.encode())  # segmented download
            assert bus.upload(1, 0x2000, 0, "str") == NOTES  # segmented upload
            with pytest.raises(SdoError, match=r"slave 1, object 0x1018:01: .*0x06010002: attempt to write a read-only object"):
                bus.download(1, 0x1018, 1, b"\x01\x00\x00\x00")
            with pytest.raises(SdoError, match=r"object 0x6060:00: .*0x06020000: object does not exist"):
                bus.upload(1, 0x6060, 0)
            with pytest.raises(SdoError, match=r"slave 2, object 0x1000:00: the slave has no CoE mailbox"):
                bus.upload(2, 0x1000, 0)
            with pytest.raises(SdoError, match=r"the slave sent 4 bytes, a u8 has 1"):
                bus.upload(1, 0x1018, 4, "u8")
            # 5 % of the frames lost (once enumerated: SOEM's enumeration sends each datagram once)
            assert link.send("drop 0.05") == "ok"
            done = 0
            for k in range(20):  # each transfer completes, or fails saying so
                text = f"{k}: " + NOTES[: 150 + 7 * k]
                try:
                    bus.download(1, 0x2000, 0, text.encode())
                    assert bus.upload(1, 0x2000, 0, "str") == text
                    done += 1
                except SdoError as e:
                    assert "slave 1, object 0x2000:00" in str(e), e
            assert done >= 12, f"only {done} of 20 segmented round trips went through 5 % frame loss"
            print(f"\nunder 5 % frame loss: {done} of 20 segmented download + upload pairs went through")


@soem
def test_the_service_tools_on_the_command_line():
    import json
    import subprocess
    import sys

    def plugwork(*args):
        return subprocess.run([sys.executable, "-m", "plugwork", *args], capture_output=True, text=True, timeout=120)

    with emulated_link("--example", "arm4_pen") as link:
        bus = f"soem:{link.iface}"
        r = plugwork("slaves", "--bus", bus, "--json")
        assert r.returncode == 0, r.stderr
        slaves = json.loads(r.stdout)
        assert len(slaves) == 8 and slaves[0]["mailbox"] == ["CoE"] and slaves[0]["product_code"] == 0x02010301
        joints = [s for s in slaves if s["name"].startswith("joint")]
        assert len(joints) == 4 and all((s["outputs_bytes"], s["inputs_bytes"]) == (6, 12) for s in joints)
        assert all(s["state"] == "SAFE-OP" for s in slaves)  # mapped, as slaveinfo leaves them
        table = plugwork("slaves", "--bus", bus)
        assert "SAFE-OP" in table.stdout and "CoE" in table.stdout
        r = plugwork("sdo", "upload", "--bus", bus, "--slave", "1", "0x1008:00", "--type", "str")
        assert r.returncode == 0 and r.stdout.strip() == "base_single", r.stderr
        r = plugwork("sdo", "download", "--bus", bus, "--slave", "1", "0x2000:00", "cell 3, left", "--type", "str")
        assert r.returncode == 0, r.stderr
        r = plugwork("sdo", "upload", "--bus", bus, "--slave", "1", "0x2000", "--type", "str", "--json")
        assert json.loads(r.stdout)["value"] == "cell 3, left"
        r = plugwork("sdo", "download", "--bus", bus, "--slave", "1", "0x1018:04", "7", "--type", "u32")
        assert r.returncode == 2 and "0x06010002: attempt to write a read-only object" in r.stderr
        r = plugwork("sdo", "download", "--bus", bus, "--slave", "1", "0x2000:00", "300", "--type", "u8")
        assert r.returncode == 2 and "'300' does not fit the type u8" in r.stderr
        r = plugwork("pdos", "--bus", bus, "--slave", "2", "--json")
        assert r.returncode == 0, r.stderr
        pdos = {p["direction"]: p for p in json.loads(r.stdout)}
        assert [(e["index"], e["bits"], e["type"]) for e in pdos["outputs"]["entries"]] == [(0x6071, 32, "f32"), (0x6040, 16, "u16")]
        assert [e["index"] for e in pdos["inputs"]["entries"]] == [0x6064, 0x606C, 0x6077] and pdos["inputs"]["sm"] == 3
        assert "no process data" in plugwork("pdos", "--bus", bus, "--slave", "1").stdout
        r = plugwork("sdo", "upload", "--bus", bus, "--slave", "9", "0x1000:00")
        assert r.returncode == 2 and "slaves 1..8" in r.stderr
        r = plugwork("sdo", "upload", "--bus", bus, "--slave", "1", "0x1000:zz")
        assert r.returncode == 2 and "INDEX:SUBINDEX" in r.stderr


def test_the_sii_pdo_categories_read_back_entry_by_entry():
    """The reader of ETG.2010 categories against the SII image the emulated drive carries."""
    from plugwork.bus.slave.esc import sii_image
    from plugwork.bus.standard.layout import INPUTS, OUTPUTS
    from plugwork.bus.standard.sii import categories, pdos

    image = sii_image(SiiIdentity(0x504C57, 0x01020201, 1, 7, "joint_elbow_m", process_data=True, mailbox=True))
    word = lambda a: struct.unpack_from("<H", image, 2 * a)[0]  # noqa: E731
    assert set(categories(word)) == {R.CAT_STRINGS, R.CAT_GENERAL, R.CAT_SM, R.CAT_FMMU, R.CAT_TXPDO, R.CAT_RXPDO}
    out, inp = pdos(word)
    assert (out.direction, out.index, out.sm) == ("outputs", 0x1600, 2) and (inp.index, inp.sm) == (0x1A00, 3)
    assert [(e.index, e.bits) for e in out.entries] == [(obj, bits) for _, obj, _, bits in OUTPUTS]
    assert [(e.index, e.type) for e in inp.entries] == [(obj, "f32") for _, obj, _, _ in INPUTS]
    assert pdos(lambda a: struct.unpack_from("<H", sii_image(SiiIdentity(1, 2, 3, 4, "x")), 2 * a)[0]) == []


@soem
def test_an_emergency_holds_the_robot_naming_slave_code_and_register(catalog):
    """The emulated base reports an over-temperature (CiA 301 0x4210, error register generic
    + temperature) through its mailbox: the runtime over SOEM holds, saying who and what."""
    from plugwork.bus.master.soem import SoemBackend
    from plugwork.control import PAPER_STACK
    from plugwork.runtime import ControllerPlugin, Runtime

    with emulated_link("--example", "arm4_pen", "--plant", "mujoco", "--lockstep") as link:
        backend = SoemBackend(link.iface, cycle_timeout_us=20_000)
        try:
            rt = Runtime(backend, catalog, [ControllerPlugin(PAPER_STACK)], watch_hz=20).start()
            rt.run(0.3)
            assert not rt.holding
            assert link.send("emergency 1 4210 09") == "ok"
            for _ in range(2000):
                rt.cycle()
                if rt.holding:
                    break
            assert rt.holding, "the emergency did not hold the robot"
            assert rt.hold_reason.startswith("slave 1 (base_single) sent an emergency: error code 0x4210 (device "
                                             "temperature), error register 0x09 (generic, temperature)"), rt.hold_reason
            for _ in range(2000):  # read again at the next poll: the bus is modelled afresh, the robot held until then
                rt.cycle()
                if not rt.holding:
                    break
            assert not rt.holding and rt.reconfigurations[-1].ok
        finally:
            backend.close()
