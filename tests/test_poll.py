"""The bus poll read one datagram per cycle, and the ESC's process-data watchdog as ETG
slaves have it: SAFE-OP with an error that only an acknowledgement clears."""

from __future__ import annotations

import struct
import threading
import time

from plugwork.bus.master import poll as P
from plugwork.bus.standard import registers as R
from plugwork.bus.slave.esc import Esc, SiiIdentity


class Reads:
    """Reads that record the thread and the loop's step they ran in; `failing[i]` = how many
    times read i fails before it answers (-1: never)."""

    def __init__(self, n: int, failing: dict[int, int] | None = None) -> None:
        self.failing = dict(failing or {})
        self.log: list[tuple[int, int, int]] = []  # (read, thread, step)
        self.step = 0
        self.reads = [self._read(i) for i in range(n)]

    def _read(self, i: int):
        def read():
            self.log.append((i, threading.get_ident(), self.step))
            left = self.failing.get(i, 0)
            if left:
                self.failing[i] = left - 1
                raise RuntimeError("no working counter")
            return i * 10
        return read


def _looping(poll: P.Poll, reads: Reads, stop: threading.Event) -> threading.Thread:
    def loop():
        while not stop.is_set():
            reads.step += 1
            poll.step()
            time.sleep(0.001)
    t = threading.Thread(target=loop, daemon=True)
    t.start()
    while poll._loop is None:
        time.sleep(0.001)
    return t


def test_a_sweep_is_read_by_the_loop_one_datagram_a_cycle():
    reads = Reads(12, failing={3: 2, 7: -1})
    poll = P.Poll(reads.reads)
    stop = threading.Event()
    loop = _looping(poll, reads, stop)
    try:
        found = poll.sweep()
    finally:
        stop.set()
        loop.join()
    # read 3 answers at its third try; read 7 never does (None after TRIES)
    assert found == [i * 10 if i != 7 else None for i in range(12)]
    assert {thread for _, thread, _ in reads.log} == {loop.ident}  # the caller sent nothing
    steps = [step for _, _, step in reads.log]
    assert len(steps) == len(set(steps)) == 12 + 2 + (P.TRIES - 1)  # one datagram per cycle, never two
    assert sum(1 for i, _, _ in reads.log if i == 7) == P.TRIES


def test_without_a_loop_the_caller_reads_the_sweep_itself():
    reads = Reads(5, failing={1: 1})
    poll = P.Poll(reads.reads)
    assert poll.sweep() == [0, 10, 20, 30, 40]
    assert {thread for _, thread, _ in reads.log} == {threading.get_ident()}
    poll.step()  # this thread is now the loop: a sweep asked here is read at once, not waited for
    t0 = time.monotonic()
    assert poll.sweep() == [0, 10, 20, 30, 40] and time.monotonic() - t0 < P.PATIENCE_S / 2


def test_a_loop_that_stops_leaves_the_rest_to_the_caller(monkeypatch):
    monkeypatch.setattr(P, "PATIENCE_S", 0.2)
    reads = Reads(4)
    poll = P.Poll(reads.reads)
    stop = threading.Event()
    loop = _looping(poll, reads, stop)
    stop.set()
    loop.join()  # stepped a moment ago, then stopped
    assert poll.sweep() == [0, 10, 20, 30]
    assert {thread for _, thread, _ in reads.log} == {threading.get_ident()}


def _esc_in_op() -> Esc:
    esc = Esc((0, 1), SiiIdentity(0xABC, 0x02010301, 1, 4242, "joint", process_data=True))
    for state in (R.AL_PREOP, R.AL_SAFEOP, R.AL_OP):
        esc.write(R.AL_CONTROL, struct.pack("<H", state))
    assert esc.al_state() == R.AL_OP
    return esc


def _status(esc: Esc) -> tuple[int, int]:
    return esc.read(R.AL_STATUS, 1)[0], struct.unpack("<H", esc.read(R.AL_STATUS_CODE, 2))[0]


def test_a_watchdog_that_runs_out_takes_the_slave_to_safe_op_until_acknowledged():
    esc = _esc_in_op()
    tau, hold = esc.drive_cycle(commanded=True, watchdog_ran_out=False)
    assert not hold and esc.read(R.WATCHDOG_STATUS_PD, 1)[0] & 1
    _, hold = esc.drive_cycle(commanded=True, watchdog_ran_out=True)
    assert hold and _status(esc) == (R.AL_SAFEOP | R.AL_ERROR, R.SYNC_MANAGER_WATCHDOG)
    assert not esc.read(R.WATCHDOG_STATUS_PD, 1)[0] & 1
    esc.write(R.AL_CONTROL, struct.pack("<H", R.AL_OP))  # OP without an acknowledgement: ignored
    assert _status(esc) == (R.AL_SAFEOP | R.AL_ERROR, R.SYNC_MANAGER_WATCHDOG)
    esc.write(R.AL_CONTROL, struct.pack("<H", R.AL_SAFEOP | R.AL_ACKNOWLEDGE))
    assert _status(esc) == (R.AL_SAFEOP, 0)
    esc.write(R.AL_CONTROL, struct.pack("<H", R.AL_OP))
    assert esc.al_state() == R.AL_OP
    _, hold = esc.drive_cycle(commanded=True, watchdog_ran_out=False)
    assert not hold


def test_a_request_down_is_taken_with_the_error_set():
    """As SOEM's reset to INIT at every enumeration expects (it acknowledges too)."""
    esc = _esc_in_op()
    esc.drive_cycle(commanded=True, watchdog_ran_out=True)
    esc.write(R.AL_CONTROL, struct.pack("<H", R.AL_INIT))
    assert _status(esc) == (R.AL_INIT, 0)
