"""Identification from the service: the robot excited by the loop, its units estimated away
from it, the results kept by serial in the module store and the robot remodelled with them.

Two desks, as for drawings: the excitation desk lives with the loop (it starts an excitation
at a cycle boundary, watches it end and hands over what it recorded as plain arrays); the
identification desk lives with the service (it designs each excitation, waits for it, makes
the estimate, which takes the interpreter for seconds, and stores it). With the loop in a
process of its own, the service's desk talks to the excitation desk by name, like every other.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import IdentificationError, PlugworkError
from ..identify import Dataset, ExcitePlugin, design_excitation
from ..identify.estimate import MIN_SAMPLES
from ..identify.session import MAX_PASSES, ExcitationLog, estimate, too_few, wanted_samples
from .modes import Mode, Refused

if TYPE_CHECKING:
    from ..identify.excitation import Excitation
    from ..model import RobotModel
    from ..runtime import Runtime
    from ..store import ModuleStore
    from .host import Door

#: the service looks at the excitation this often (s)
POLL_S = 0.1


@dataclass(frozen=True)
class ExciteStart:
    """What an excitation is designed from: the robot (its model version), where it stands,
    the loop's period, and the name its results are kept under."""

    version: int
    q: np.ndarray
    period: float
    label: str


class ExcitationDesk:
    """The loop's side: one excitation at a time, in mode `identifying`; it ends in `running`
    with its record, or held with the reason it stopped."""

    def __init__(self, door: "Door", plugin: ExcitePlugin) -> None:
        self.door, self.plugin = door, plugin
        self._outcome: ExcitationLog | str | None = None

    def excite_start(self) -> ExciteStart:
        """Where an excitation would start now."""
        rt, state = self.door.rt, self.door.state
        last = rt.reconfigurations[-1] if rt.reconfigurations else None
        label = last.folder.name if last is not None and last.folder else f"{rt.robot.name} v{rt.version:03d}"
        return ExciteStart(state.model_version, state.q.copy(), rt.period, label)

    def begin(self, excitation: "Excitation", version: int) -> dict:
        """Excite the robot along `excitation` (approached from where it is), if it runs and is
        still the robot the excitation was designed for."""
        def fn(rt):
            self.door.require(Mode.RUNNING)
            if rt.version != version:
                raise Refused("the robot changed since the excitation was designed; start again")
            self._outcome = None
            self.door.enter(Mode.IDENTIFYING)
            self.plugin.begin(rt, excitation)
            self.door.event("mode", f"mode: running → identifying ({excitation.duration:g} s of excitation after "
                            f"{self.plugin.APPROACH_S:g} s to its start)", **{"from": Mode.RUNNING, "to": Mode.IDENTIFYING})
            return {"duration_s": excitation.duration}
        return self.door.call(fn)

    def collected(self) -> ExcitationLog | str | float:
        """The excitation's record once it is over, the reason it stopped, or how far it is (0..1)."""
        return self._outcome if self._outcome is not None else self.plugin.progress

    def remodel(self, reason: str) -> None:
        """Have the runtime build the model again (new identified parameters in the store)."""
        self.door.call(lambda rt: rt.remodel(reason))

    # the loop's hooks -------------------------------------------------------------------------
    def observe(self, rt: "Runtime") -> None:
        """An excitation that ended, stopped, or that the runtime's hold cut short."""
        if self.door.mode != Mode.IDENTIFYING:
            return
        if rt.holding:
            self.plugin.cut_short(rt, f"the robot is held ({rt.hold_reason})")
        if self.plugin.aborted:
            self._outcome = self.plugin.aborted
            self.door.enter(Mode.HELD, self.plugin.aborted)
            self.door.event("refused", f"identification stopped: {self.plugin.aborted}; mode: identifying → held",
                            reason=self.plugin.aborted)
        elif not self.plugin.active:
            self._outcome = self.plugin.log()
            self.door.enter(Mode.RUNNING)
            self.door.event("mode", "mode: identifying → running (the excitation is over)",
                            **{"from": Mode.IDENTIFYING, "to": Mode.RUNNING})

    def on_mode(self, rt: "Runtime", before: Mode, after: Mode) -> None:
        """Leaving `identifying` before the excitation is over stops it."""
        if before == Mode.IDENTIFYING and after != Mode.IDENTIFYING and self.plugin.active:
            self.plugin.cut_short(rt, f"mode: identifying → {after}")
            self._outcome = self.plugin.aborted


class IdentificationDesk:
    """The service's side: one identification at a time. `excitation` is the loop's desk (or
    the door to it), `robot_of(version)` the robot of a model version, `store()` the module
    store, `announce(**data)` an event for the stream."""

    def __init__(self, excitation, robot_of: Callable[[int], "RobotModel"], store: Callable[[], "ModuleStore | None"],
                 announce: Callable[..., None]) -> None:
        self.excitation, self.robot_of, self.store, self.announce = excitation, robot_of, store, announce
        self._busy = threading.Lock()

    def run(self, duration: float, seed: int = 0, payload: bool = False) -> dict:
        """Excite, estimate, keep by serial, remodel (blocking: call it off the event loop); the report."""
        store = self.store()
        if store is None:
            raise Refused("this service has no module store to keep an identification in", 409)
        if not self._busy.acquire(blocking=False):
            raise Refused("an identification is running; wait for its result", 409)
        try:
            store.check_writable()  # refused before anything moves
            start = self.excitation.excite_start()
            robot = self.robot_of(start.version)
            self.announce(message=f"identification: designing a {duration:g} s excitation of the {robot.dof}-DOF robot",
                          progress=0.0)
            data, last = self._excite(robot, start, duration, seed)
            self.announce(message=f"identification: estimating from {len(data)} samples", progress=1.0)
            try:
                result = estimate(robot, data, last, payload)
            except PlugworkError as e:
                raise Refused(f"identification: {e}", 422) from None
            kind = "payload" if payload else "full"
            store.identified(start.label, kind, result.units.values(), result.summary())
            self.excitation.remodel(f"identified parameters of {len(result.units)} units")
            report = {"robot": start.label, "dof": robot.dof, "joints": [j.name for j in robot.joints], "kind": kind,
                      "excitation_s": duration, "store": store.location, **result.report()}
            self.announce(message=f"identification {result.outcome or 'done'}: {len(result.units)} units kept by "
                                  f"serial; the robot is held and remodelled with them", progress=1.0, done=True,
                          outcome=result.outcome, units=len(result.units))
            return report
        except Refused as e:
            self.announce(message=f"identification refused: {e}", progress=0.0, done=True, outcome="refused")
            raise
        except IdentificationError as e:  # too few usable samples
            self.announce(message=f"identification refused: {e}", progress=0.0, done=True, outcome="refused")
            raise Refused(str(e), 422) from None
        finally:
            self._busy.release()

    def _excite(self, robot: "RobotModel", start: ExciteStart, duration: float, seed: int) -> tuple[Dataset, ExcitationLog]:
        """Excitations on fresh trajectories until enough samples are usable (as `excite`)."""
        wanted = wanted_samples(duration, start.period)
        parts: list[Dataset] = []
        for k in range(MAX_PASSES):
            design = design_excitation(robot, robot.q_home, duration, seed=seed + k)
            self.excitation.begin(design, start.version)
            last = self._wait(k)
            parts.append(last.dataset())
            data = Dataset.concat(parts)
            if len(data) >= wanted:
                return data, last
        if len(data) < MIN_SAMPLES:
            raise too_few(data, last, duration)
        return data, last

    def _wait(self, k: int) -> ExcitationLog:
        said = -1.0
        while True:
            got = self.excitation.collected()
            if isinstance(got, ExcitationLog):
                return got
            if isinstance(got, str):
                raise Refused(f"identification stopped: {got}", 409)
            if got - said >= 0.05:
                said = got
                self.announce(message=f"identification: excitation {k + 1}, {100 * got:.0f} %", progress=float(got))
            time.sleep(POLL_S)
