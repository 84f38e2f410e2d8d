"""Identification on a running robot: the excitation as a runtime plugin, then the estimate.

While it excites, the plugin tracks the trajectory with the robot's own model (computed
torque with stiff joint gains) and records the measured joints and torques (the modules'
torque sensors: what the motors gave, after the bus's delay and through their own torque
constants); when the trajectory ends the controller takes over again where the robot stopped.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pinocchio as pin

from ..catalog.units import friction_torque
from ..errors import IdentificationError
from ..model import RobotModel
from ..runtime import ControllerPlugin, Plugin, Runtime
from .actuators import Calibration, calibrate
from .filtering import judged, robot_cycles
from .estimate import MIN_SAMPLES, Dataset, Identification, check_fit, identify, identify_payload, with_actuators
from .excitation import Excitation, Workspace, design_excitation

TRACKING_LIMIT = 0.3  # rad: the excitation stops (and the controller holds) beyond this error
WANTED_SAMPLES = 500  # usable samples an identification wants (at most half what one pass can give)
MAX_PASSES = 4  # excitations run, each with its own trajectory, until that many are usable


class ExcitePlugin(Plugin):
    """Runs after the controller plugin; while active, its torque replaces the controller's."""

    STIFFNESS, DAMPING = 900.0, 60.0  # 1/s², 1/s: joint gains, times the mass matrix
    APPROACH_S = 3.0  # to the excitation's start pose, not recorded

    def __init__(self, control: ControllerPlugin, clock: Callable[[], float] | None = None) -> None:
        """`clock` stamps each sample; by default the wall clock for a paced loop (its samples
        are as far apart as it says) and the loop's own time for an unpaced one, or for a
        backend whose world steps with the loop (`steps_with_the_loop`: a simulated rig)."""
        self.control = control
        self.clock = clock
        self.excitation: Excitation | None = None
        self.aborted = ""

    @property
    def active(self) -> bool:
        """Whether an excitation is under way."""
        return self.excitation is not None and not self.aborted and self._i < len(self.q)

    def begin(self, rt: Runtime, excitation: Excitation) -> None:
        """Move from where the robot is to the excitation's start (smoothly, in APPROACH_S), then excite."""
        self.excitation, self.aborted = excitation, ""
        self.control.step_aside()  # its torque would be replaced every cycle
        self._from = rt.api.q.copy()
        self.start = rt.time + self.APPROACH_S
        self._i = 0
        steps = int(round(excitation.duration / rt.period))
        # the whole trajectory at the loop's rate, so that a cycle only indexes it
        self._ref = excitation.sample(np.arange(steps) * rt.period)
        n = rt.robot.dof
        self.q, self.v, self.tau, self.sent = (np.zeros((steps, n)) for _ in range(4))
        self.cycles, self.stamps = np.zeros(steps, dtype=np.int64), np.zeros(steps)
        # a world that steps with the loop (a simulated rig) is on time by the loop's count
        # whatever the wall clock says: a busy machine's late cycles leave its data whole
        paced = rt.realtime and not getattr(rt.backend, "steps_with_the_loop", False)
        self._clock = self.clock or (time.perf_counter if paced else (lambda: rt.time))
        self._period = rt.period
        self.model = rt.robot.dynamics.model
        self.data = rt.robot.dynamics.data
        self.effort = np.array([j.effort for j in rt.robot.joints])
        self.gain = np.array([j.torque_gain for j in rt.robot.joints])  # the runtime divides by it
        known = [j.friction_identified for j in rt.robot.joints]
        self.viscous = np.array([j.viscous if k else 0.0 for j, k in zip(rt.robot.joints, known)])
        self.coulomb = np.array([j.coulomb if k else 0.0 for j, k in zip(rt.robot.joints, known)])

    def reshape(self, rt: Runtime) -> None:
        """A change of the robot aborts an excitation under way."""
        if self.active:
            self.aborted = "the robot changed during the excitation"
            self.control.resume(rt)

    def run(self, rt: Runtime, t: float) -> None:
        """Track the excitation (after the approach to its start) and record the joints."""
        if not self.active:
            return
        if t < self.start:
            q_d, v_d, a_d = self._approach(t - self.start + self.APPROACH_S)
        else:
            k = min(self._i, len(self.q) - 1)
            q_d, v_d, a_d = self._ref[0][k], self._ref[1][k], self._ref[2][k]
        q, v = rt.api.q, rt.api.v
        e = q_d - q
        if np.abs(e).max() > TRACKING_LIMIT:
            k = int(np.argmax(np.abs(e)))
            self.aborted = f"joint {rt.robot.joints[k].name} left its trajectory by {e[k]:.2f} rad"
            self.control.resume(rt)
            return
        a = a_d + self.STIFFNESS * e + self.DAMPING * (v_d - v)
        tau = pin.rnea(self.model, self.data, q, v, a) + friction_torque(self.viscous, self.coulomb, v)
        tau = np.clip(tau, -self.effort, self.effort)
        rt.command[:] = tau
        if t < self.start:
            return
        i = self._i
        # what the torque sensors measured (what the motors gave), and what the drives were told
        self.q[i], self.v[i], self.tau[i], self.sent[i] = q, v, rt.api.tau, tau / self.gain
        self.cycles[i], self.stamps[i] = rt.stats.cycles, self._clock()
        self._i += 1
        if self._i == len(self.q):
            self.control.resume(rt)

    def _approach(self, t: float):
        x = min(max(t / self.APPROACH_S, 0.0), 1.0)
        s, ds, dds = 10 * x**3 - 15 * x**4 + 6 * x**5, 30 * x**2 - 60 * x**3 + 30 * x**4, 60 * x - 180 * x**2 + 120 * x**3
        d = self.excitation.q0 - self._from
        return self._from + s * d, ds / self.APPROACH_S * d, dds / self.APPROACH_S**2 * d

    @property
    def progress(self) -> float:
        """Fraction of the excitation done."""
        return self._i / len(self.q) if self.excitation is not None else 0.0

    def cut_short(self, rt: Runtime, reason: str) -> None:
        """Stop an excitation under way (the controller takes over where the robot is)."""
        if self.active:
            self.aborted = reason
            self.control.resume(rt)

    def log(self) -> "ExcitationLog":
        """What the last excitation recorded (copies: the plugin may excite again)."""
        k = self._i
        return ExcitationLog(self.q[:k].copy(), self.v[:k].copy(), self.tau[:k].copy(), self.sent[:k].copy(),
                             self.stamps[:k].copy(), self.cycles[:k].copy(), self._period)

    def timing(self) -> tuple[int, int, int]:
        """(cycles recorded, late, lost) of the last excitation (see ExcitationLog.timing)."""
        return self.log().timing()

    def calibration(self) -> Calibration:
        """The drives' torque gains, sensor offsets and delay over the last excitation."""
        return self.log().calibration()

    def dataset(self) -> Dataset:
        """The recorded samples, those near a lost or late cycle left out."""
        return self.log().dataset()


@dataclass(frozen=True)
class ExcitationLog:
    """One excitation's record, sample by sample: measured joints and torques, the torque the
    drives were told, when (the clock's stamp and the loop's cycle). Plain arrays, so that
    the estimate can be made away from the loop (another thread, another process)."""

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    sent: np.ndarray
    stamps: np.ndarray
    cycles: np.ndarray
    period: float

    def timing(self) -> tuple[int, int, int]:
        """(cycles recorded, cycles late by Dataset.LATE of the period or more, cycles lost)."""
        steps, gaps = np.diff(self.cycles), np.diff(self.stamps)
        return len(self.q), int(np.sum(np.abs(gaps - self.period) >= Dataset.LATE * self.period)), int(np.sum(steps - 1))

    def calibration(self) -> Calibration:
        """The drives' torque gains, sensor offsets and delay."""
        at = robot_cycles(self.stamps, self.cycles, self.period)
        return calibrate(self.sent, self.tau, at, self.period,
                         judged(at, Dataset.on_time(self.stamps, self.cycles, self.period), self.period))

    def dataset(self) -> Dataset:
        """The recorded samples, those near a lost or late cycle left out."""
        return Dataset.from_log(self.q, self.v, self.tau, self.stamps, self.cycles, self.period)


def wanted_samples(duration: float, period: float) -> float:
    """Usable samples an identification wants from excitations of `duration` (at most half
    what one pass can give)."""
    return min(WANTED_SAMPLES, duration / period / Dataset.EVERY / 2)


def too_few(data: Dataset, last: ExcitationLog, duration: float) -> IdentificationError:
    """Why excitations that left `data` cannot be identified from (the last one's timing)."""
    recorded, late, lost = last.timing()
    return IdentificationError(
        f"only {len(data)} usable samples in {MAX_PASSES} excitations of {duration:g} s: most cycles were late or "
        f"lost (the last: {late} of {recorded} cycles more than 15 % off the period, {lost} lost; give the loop "
        "real-time priority, a quieter machine or a longer excitation)")


def estimate(robot: RobotModel, data: Dataset, last: ExcitationLog, payload: bool = False) -> Identification:
    """The units' parameters (or the payload) from excitation data, the drives calibrated on
    the last excitation, the fit checked on held-out data."""
    if payload:
        result = identify_payload(robot, data)
    else:
        result = with_actuators(identify(robot, data), robot, last.calibration())
    result.outcome = check_fit(result)
    return result


def excite(rt: Runtime, plugin: ExcitePlugin, duration: float, *, seed: int = 0, workspace: Workspace = Workspace(),
           start: np.ndarray | None = None, progress: Callable[[float], None] | None = None,
           note: Callable[[str], None] | None = None) -> Dataset:
    """Design an excitation about `start` (default: the robot's home pose), go there, run it
    on `rt` and return what it recorded. When late or lost cycles leave too few usable
    samples (a busy machine), it excites again on another trajectory, up to MAX_PASSES."""
    q0 = rt.robot.q_home if start is None else np.asarray(start, float)
    wanted = wanted_samples(duration, rt.period)
    parts: list[Dataset] = []
    for k in range(MAX_PASSES):
        # the first before the loop runs (on a bus: before the first torque); the others beside it
        design = _cycling(rt, k > 0, design_excitation, rt.robot, q0, duration, seed=seed + k, workspace=workspace)
        parts.append(_excite_once(rt, plugin, design, progress))
        data = Dataset.concat(parts)
        if len(data) >= wanted:
            return data
        if note is not None and k + 1 < MAX_PASSES:
            note(f"{len(data)} usable samples so far, {wanted:.0f} wanted (the others were next to late or lost "
                 f"cycles): exciting again ({k + 2}/{MAX_PASSES})")
    if len(data) < MIN_SAMPLES:
        raise too_few(data, plugin.log(), duration)
    return data


def _cycling(rt: Runtime, running: bool, fn: Callable, *args, **kwargs):
    """`fn(*args, **kwargs)`; on a bus whose drives watch the master, in a worker while the
    loop keeps cycling, since a master that stops for longer than their watchdog sends them
    to SAFE-OP: a paced loop once it is `running` (before, no torque went out), an unpaced
    one always (it has been running). A simulation waits for it, so that a run is the same
    every time."""
    watched = getattr(rt.backend, "watchdog_ms", 0) > 0
    if not (watched and (running or not rt.realtime)):
        return fn(*args, **kwargs)
    with ThreadPoolExecutor(1, thread_name_prefix="plugwork-design") as pool:
        done = pool.submit(fn, *args, **kwargs)
        while not done.done():
            rt.cycle()
        return done.result()


def _excite_once(rt: Runtime, plugin: ExcitePlugin, ex: Excitation, progress: Callable[[float], None] | None) -> Dataset:
    plugin.begin(rt, ex)
    while plugin.active:
        if rt.holding and rt.time - plugin.start > 1.0:
            plugin.control.resume(rt)
            raise IdentificationError(f"the robot is held ({rt.hold_reason}): identification stopped")
        rt.cycle()
        if progress is not None and rt.stats.cycles % 1000 == 0:
            progress(plugin.progress)
    if plugin.aborted:
        raise IdentificationError(f"identification stopped: {plugin.aborted}")
    rt.run(0.2)
    return plugin.dataset()


def identify_running(rt: Runtime, plugin: ExcitePlugin, duration: float, *, payload: bool = False, seed: int = 0,
                     workspace: Workspace = Workspace(), start: np.ndarray | None = None,
                     progress: Callable[[float], None] | None = None,
                     note: Callable[[str], None] | None = None) -> Identification:
    """Excite a running robot, identify its units, and check the fit on held-out data."""
    data = excite(rt, plugin, duration, seed=seed, workspace=workspace, start=start, progress=progress, note=note)
    return estimate(rt.robot, data, plugin.log(), payload)
