"""The state board: the loop process's newest state in shared memory, written once per cycle
and read by the service without a lock (a seqlock), so that neither ever waits for the other.
It holds bytes: `host.pack_state` makes them from a published state (~13 µs, where pickling
the state as it is takes ~40 µs of the loop's cycle).

The writer makes the sequence number odd, writes the state, then makes it even again; a
reader copies the state between two reads of the sequence number and keeps the copy only
when both are the same even number. x86's stores and loads are seen in program order, which
is what the two plain writes of the sequence number rely on.
"""

from __future__ import annotations

import time
from multiprocessing import shared_memory
import numpy as np

from ..errors import PlugworkError

#: the board's size: a published state of the largest robot plugwork models is ~60 kB
SIZE = 1 << 20
_HEADER = 16  # the sequence number and the state's length, two uint64


class StateBoard:
    """One shared-memory segment holding the newest published state, as bytes."""

    def __init__(self, name: str, *, create: bool) -> None:
        """`create`: the writer's side (the loop process), which owns and removes the segment;
        otherwise a reader attaches to it by name. A spawned loop process shares its service's
        resource tracker, which removes the segment when both have ended, also after a kill."""
        try:
            self._shm = shared_memory.SharedMemory(name=name, create=create, size=SIZE if create else 0)
        except FileNotFoundError:
            raise PlugworkError(f"no state board {name!r}: the loop process that writes it has ended") from None
        self.name, self.owner = name, create
        self._head = np.ndarray((2,), np.uint64, buffer=self._shm.buf)
        self._seen: tuple[int, bytes | None] = (-1, None)
        if create:
            self._head[:] = 0

    def write(self, data: bytes) -> None:
        """Publish a state (loop side)."""
        if len(data) > SIZE - _HEADER:
            raise PlugworkError(f"a published state of {len(data)} bytes does not fit the state board ({SIZE} bytes)")
        seq = int(self._head[0])
        self._head[0] = seq + 1
        self._shm.buf[_HEADER:_HEADER + len(data)] = data
        self._head[1] = len(data)
        self._head[0] = seq + 2

    def read(self, patience_s: float = 1.0) -> bytes | None:
        """The newest state (None before the first); the very object read last when nothing
        is new, so that a reader can keep what it made of it. A writer descheduled in the
        middle of a write (a busy machine) is waited for, yielding, at most `patience_s`."""
        end = None
        while True:
            seq = int(self._head[0])
            if seq == self._seen[0]:
                return self._seen[1]
            if not seq & 1:
                data = bytes(self._shm.buf[_HEADER:_HEADER + int(self._head[1])])
                if int(self._head[0]) == seq:
                    self._seen = (seq, data if seq else None)
                    return self._seen[1]
            now = time.monotonic()
            end = end or now + patience_s
            if now > end:
                raise PlugworkError(f"state board {self.name!r}: no whole state in {patience_s:g} s (is its "
                                    "writer stopped in the middle of a write?)")
            time.sleep(0)  # let the writer finish

    def close(self) -> None:
        """Detach; the owner also removes the segment."""
        self._head = None
        self._shm.close()
        if self.owner:
            self._shm.unlink()
