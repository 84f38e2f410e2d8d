"""The bus's registers read a few at a time between process-data cycles.

A look at the bus (every slave's DL and AL status, each mailbox, each clock's sync error) is
a dozen or more datagrams, and pysoem holds the interpreter through each one: sent from
another thread they take the loop's turn for as long as the interpreter lets them (13.5 ms
at worst against the Python emulator: `bench ethercat`'s poll_gap keys). Here the loop
makes one read after each process-data exchange (`step`), so no cycle waits for more than
one datagram; whoever wants
a pass (the bus watcher, in its own thread) asks for one and waits for it (`sweep`). A loop
that does not run (or a call from the loop's own thread) gets the pass read at once.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

#: how many cycles one read may be tried in before it counts as not answered
TRIES = 3
#: how long a sweep waits for the loop to read it, before it reads what is left itself
PATIENCE_S = 1.0


class Poll:
    """One pass at a time over `reads` (each returns its value or raises on a lost frame);
    a read that fails `TRIES` times in a row gives None."""

    def __init__(self, reads: Sequence[Callable[[], object]]) -> None:
        self.reads = list(reads)
        self._lock = threading.Lock()  # the loop's step and a reader's own pass share the cursor
        self._done = threading.Event()
        self._wanted = False
        self._results: list[object] = []
        self._failures = 0
        self._loop: int | None = None  # the thread that steps, once one has
        self._stepped = 0.0  # when it last did

    def step(self) -> None:
        """In the loop, after a process-data exchange: the next read of a pass asked for."""
        self._loop, self._stepped = threading.get_ident(), time.monotonic()
        with self._lock:
            if self._wanted:
                self._advance()

    def sweep(self, at_once: bool = False) -> list[object]:
        """A whole pass: read by the loop, one datagram a cycle, or here when no loop runs
        (or `at_once`: the caller holds the loop off the bus)."""
        looping = (not at_once and self._loop not in (None, threading.get_ident())
                   and time.monotonic() - self._stepped < PATIENCE_S)
        with self._lock:
            self._results, self._failures, self._wanted = [], 0, bool(self.reads)
            self._done.clear()
        if looping and self.reads:
            self._done.wait(PATIENCE_S)
        with self._lock:
            while self._wanted:  # what the loop did not get to (it stopped, or this is its thread)
                self._advance()
            return list(self._results)

    def _advance(self) -> None:
        """One try of the pass's next read."""
        read = self.reads[len(self._results)]
        try:
            value = read()
        except Exception:  # a lost frame, a missing working counter: pysoem's own types
            self._failures += 1
            if self._failures < TRIES:
                return
            value = None
        self._results.append(value)
        self._failures = 0
        if len(self._results) == len(self.reads):
            self._wanted = False
            self._done.set()
