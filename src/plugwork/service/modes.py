"""The application's state machine: which mode the robot is in and where it may go next.

``held`` is where it starts and where every reconfiguration and fault returns it; a
transition the table does not allow is refused and leaves everything as it was.
"""

from __future__ import annotations

from enum import StrEnum


class Mode(StrEnum):
    """The robot's mode in the application (its value is what the API says)."""

    HELD = "held"
    RUNNING = "running"
    TEACHING = "teaching"
    DRAWING = "drawing"
    IDENTIFYING = "identifying"
    FAULT = "fault"


#: mode -> modes a request may move it to (``drawing`` is entered by running a drawing,
#: ``identifying`` by starting an identification)
ALLOWED: dict[Mode, frozenset[Mode]] = {
    Mode.HELD: frozenset({Mode.HELD, Mode.RUNNING, Mode.TEACHING}),
    Mode.RUNNING: frozenset({Mode.HELD, Mode.RUNNING, Mode.TEACHING, Mode.DRAWING, Mode.IDENTIFYING}),
    Mode.TEACHING: frozenset({Mode.HELD, Mode.RUNNING, Mode.TEACHING}),
    Mode.DRAWING: frozenset({Mode.HELD, Mode.RUNNING}),
    Mode.IDENTIFYING: frozenset({Mode.HELD, Mode.RUNNING}),
    Mode.FAULT: frozenset({Mode.HELD}),
}


class Refused(Exception):
    """A request the robot's current state does not allow; `status` is the HTTP code."""

    def __init__(self, message: str, status: int = 409) -> None:
        super().__init__(message)
        self.status = status


def check_transition(current: Mode, target: Mode) -> None:
    """Refuse a mode change the state machine does not allow, saying which mode the robot is in."""
    if target not in ALLOWED[current]:
        allowed = ", ".join(sorted(ALLOWED[current]))
        raise Refused(f"the robot is {current}: it cannot go to {target} from there (allowed: {allowed})")
