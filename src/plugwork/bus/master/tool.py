"""The master's side of a tool (an end effector that acts): the command it writes into the
tool's process data, and what it makes of the width the tool reports back."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Callable

from ..snapshot import SlaveRecord

from ..standard.layout import tool_bytes, tool_width
from .drive import catalog_entry

#: a tool has stopped when its width changed less than this over the last STOP_CYCLES (m)
STOPPED_WITHIN, STOP_CYCLES = 2e-4, 20
#: it holds something when it stopped this much wider than it was told (m)
HOLDING_GAP = 0.002


@dataclass(frozen=True)
class ToolReading:
    """What a tool reports, as every backend gives it: where its fingers stand, where they
    were told to go, and what that means."""

    width: float  # m, between the fingers
    command: float  # m, the width it was told
    holding: bool  # stopped wider than told: something is between the fingers
    moving: bool


def judged(width: float, command: float, stopped: bool) -> ToolReading:
    """A reading from a width, the command and whether the fingers stopped."""
    return ToolReading(width, command, stopped and width > command + HOLDING_GAP, not stopped)


@dataclass
class ToolIO:
    """One tool on the bus: its catalog actuation, its command, its recent widths."""

    actuation: object  # catalog.schema.Actuation
    command: float
    slave: object  # pysoem's slave, whose process data it is
    recent: deque = field(default_factory=lambda: deque(maxlen=STOP_CYCLES))

    def output(self) -> bytes:
        """The command as the tool's output entry carries it."""
        return tool_bytes(self.actuation.output, self.command, self.actuation.stroke)

    def read(self, inputs: bytes) -> None:
        """This cycle's inputs."""
        a = self.actuation
        self.recent.append(tool_width(a.input, inputs, a.stroke) if a.input is not None else self.command)

    def reading(self) -> ToolReading:
        """What the tool reports now (its command, until its first inputs)."""
        if not self.recent:
            return judged(self.command, self.command, False)
        stopped = len(self.recent) == self.recent.maxlen and max(self.recent) - min(self.recent) < STOPPED_WITHIN
        return judged(self.recent[-1], self.command, stopped)


def tool_expectation(catalog) -> Callable[[SlaveRecord], object | None]:
    """What the catalog says of each acting tool on a bus (SOEM backend's `tools`): its
    actuation, by the slave's identity (None for every other slave). A master that knows its
    tools writes "open" into their outputs from the first cycle, never the zeros of a fresh
    process image (a width of 0 closes a gripper)."""
    def expect(slave: SlaveRecord):
        desc = catalog_entry(catalog, slave)
        return desc.actuation if desc is not None else None

    return expect
