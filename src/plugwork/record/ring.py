"""The loop's cycles in shared memory, for a writer in another process.

One row per cycle (time, the model's number, the drawing's reference, q, v, torque,
command) in a ring of
rows that the loop fills and a writer process empties. The loop only stores numbers: no
lock, no system call, no interpreter shared with the writer. The loop publishes the count
of rows written after each row; the writer copies what is new, and a row the loop may
have overwritten while it was copied counts as lost. Rows are wide enough for `max_dof`
joints, so that one ring, made and touched before the loop starts, serves every model; each
row says which model it is of, so that the writer reads it by that model's layout.
"""

from __future__ import annotations

from multiprocessing import shared_memory

import numpy as np

_HEADER = 2  # int64: rows written since the ring was made (by the loop), rows taken (by the writer)


_PEN = slice(2, 5)  # the pen's reference in every row, whatever the model: t, model, pen, then the joints


def _width(max_dof: int) -> int:
    """Numbers per row: t, the model's number, the pen's reference (3), q, v, tau, command (dof each)."""
    return 5 + 4 * max_dof


def _slices(dof: int) -> tuple[slice, ...]:
    """Where q, v, tau, command and the pen's reference are in a row, for `dof` joints."""
    return (*(slice(5 + k * dof, 5 + (k + 1) * dof) for k in range(4)), _PEN)


class CycleRing:
    """`capacity` rows of up to `max_dof` joints in a named shared-memory block (`name`:
    the block another process made)."""

    def __init__(self, max_dof: int, capacity: int, name: str | None = None) -> None:
        if capacity & (capacity - 1):
            raise ValueError(f"a ring's capacity is a power of 2, not {capacity}")
        self.max_dof, self.capacity, self._mask = max_dof, capacity, capacity - 1
        size = 8 * (_HEADER + capacity * _width(max_dof))
        self._shm = attach(name) if name is not None else shared_memory.SharedMemory(create=True, size=size)
        self.name = self._shm.name
        self._count = np.ndarray((_HEADER,), np.int64, self._shm.buf)
        self._rows = np.ndarray((capacity, _width(max_dof)), np.float64, self._shm.buf, offset=8 * _HEADER)
        if name is None:
            self._count[:] = 0
            self._rows.fill(np.nan)  # every page touched now: none is first written (a page fault) by the loop
        self._n = 0  # the loop's side: rows written (a Python int: no shared read per cycle)
        self._taken = 0  # the loop's last look at the rows taken
        self._read = 0  # the reader's side: rows taken so far
        self.layout(0, 0)

    def layout(self, model: int, dof: int) -> None:
        """Rows of model number `model`, of `dof` joints, from the next one on."""
        self.model, self.dof = model, dof
        rows = self._rows  # views of every row: a cycle is then four stores, no view made per cycle
        self._t, self._m = rows[:, 0], rows[:, 1]
        self._joints = rows[:, 5:5 + 4 * dof].reshape(self.capacity, 4, dof)
        self._pen = rows[:, _PEN]

    # the loop's side -----------------------------------------------------------------------
    @property
    def written(self) -> int:
        """Rows written so far."""
        return self._n

    @property
    def full(self) -> bool:
        """Whether the next row would overwrite one the writer has not taken."""
        if self._n - self._taken < self.capacity:  # the shared count is read only when it may matter
            return False
        self._taken = int(self._count[1])
        return self._n - self._taken >= self.capacity

    def push(self, t: float, joints: np.ndarray, pen) -> None:
        """One cycle's row: `joints` q, v, tau and command (4 x dof, C order), `pen` the
        drawing's reference (None: none; the reader leaves NaN in every row it takes)."""
        n = self._n
        k = n & self._mask
        self._t[k] = t
        self._m[k] = self.model
        self._joints[k] = joints
        if pen is not None:
            self._pen[k] = pen
        self._n = n = n + 1
        self._count[0] = n  # after the row: a reader never takes a row before it is whole

    # the writer's side ---------------------------------------------------------------------
    def take(self, upto: int | None = None) -> tuple[np.ndarray, int]:
        """The rows written since the last take (up to row count `upto`), and how many were
        lost: overwritten before they could be taken."""
        end = int(self._count[0]) if upto is None else upto
        start = max(self._read, end - self.capacity)
        lost = start - self._read
        idx = np.arange(start, end) % self.capacity
        rows = self._rows[idx]  # a copy
        self._rows[idx, _PEN] = np.nan  # no reference in these rows until the loop writes one
        overtaken = int(self._count[0]) - self.capacity - start  # rows the loop reused while they were copied
        if overtaken > 0:
            rows, lost = rows[overtaken:], lost + overtaken
        self._read = end
        self._count[1] = end
        return rows, lost

    @staticmethod
    def models(rows: np.ndarray) -> np.ndarray:
        """The model number of each taken row."""
        return rows[:, 1].astype(int)

    @staticmethod
    def fields(rows: np.ndarray, dof: int) -> tuple[np.ndarray, ...]:
        """t, q, v, tau, command and pen of taken rows of one model of `dof` joints."""
        return (rows[:, 0], *(rows[:, s] for s in _slices(dof)))

    def close(self, unlink: bool = False) -> None:
        """Let go of the block (and remove it: its maker, once the reader has it)."""
        del self._count, self._rows, self._t, self._m, self._joints, self._pen
        self._shm.close()
        if unlink:
            self._shm.unlink()


def attach(name: str) -> shared_memory.SharedMemory:
    """A block another process made, which that process removes: not tracked here (Python
    before 3.13 would, and remove it when this process ends)."""
    from multiprocessing import resource_tracker

    shm = shared_memory.SharedMemory(name=name)
    resource_tracker.unregister(shm._name, "shared_memory")  # noqa: SLF001 - the known remedy, until 3.13's track=False
    return shm
