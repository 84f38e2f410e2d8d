"""The reconfigurable torque controller: τ = δτ + n(q, q̇), δτ from the stack of QPs."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..catalog.units import friction_torque
from ..model.geometry import MAX_PAIRS
from ..model.robot import RobotModel
from . import core
from .avoidance import CollisionAvoidance, with_pairs
from .limits import JointLimits
from .qp import level_failure, solve_levels
from .stack import PAPER_STACK, CartesianImpedance, ControlError, Posture, StackSpec
from .tasks import CartesianTask, PostureTask, Reference


@dataclass
class Status:
    """What the last step did: a QP solution or the fallback, and why."""

    mode: str = "idle"  # qp | fallback
    reason: str = ""
    fallbacks: int = 0  # steps that fell back since the controller was built


@dataclass
class Problem:
    """The stack's QPs for one state, as plain arrays."""

    rows: list[tuple[np.ndarray, np.ndarray]]  # (A, b) per priority level
    accel_rows: np.ndarray  # the accelerations bounded after the torque box: q̈ = M⁻¹ δτ, then a near pair's d̈
    lower: np.ndarray  # [δτ; q̈; d̈] bounds
    upper: np.ndarray
    nle: np.ndarray  # n(q, q̇): τ = δτ + n


_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
log = logging.getLogger(__name__)


class Controller:
    """Bind a stack spec to a robot model; `reshape` rebinds it to a new one, gains untouched.

    A step is Pinocchio's calls and one compiled call (control.core); `problem` and
    qp.solve_levels say the same in plain Python, for reading and for tests."""

    def __init__(self, robot: RobotModel, spec: StackSpec = PAPER_STACK, *, period: float = 0.001) -> None:
        self.spec = spec
        self.period = period
        self.status = Status()
        self.reshape(robot)

    # binding --------------------------------------------------------------------------------
    def reshape(self, robot: RobotModel, q: np.ndarray | None = None) -> None:
        """Rebind every task by frame name and resize everything to the new model.

        With `q` (the measured joints of a running robot) every reference starts where the
        robot is, so the first torque is the new model's gravity compensation plus damping.
        """
        model = robot.dynamics.model
        start = robot.q_home if q is None else q
        self.robot = robot
        self.model = model
        self.data = robot.dynamics.data  # the loop thread's one Data of this model
        self.limits = JointLimits.of(robot, self.spec)
        # friction feedforward for the joints whose friction was identified on their unit
        known = np.array([j.friction_identified for j in robot.joints], dtype=bool)
        # (viscous, Coulomb, Stribeck, its speed, offset): the identified law, less its load term
        self._friction = tuple(np.where(known, [getattr(j.friction, t) for j in robot.joints], fill)
                               for t, fill in FRICTION_TERMS) if known.any() else None
        self._effort_check = self.limits.effort * (1 + 1e-9)
        tips = [c.tip for c in robot.chains]
        self.levels: list[list] = []
        for i, level in enumerate(self.spec.levels, start=1):
            bound = []
            for task in level:
                if isinstance(task, Posture):
                    bound.append(PostureTask(task, start, [j.name for j in robot.joints]))
                    continue
                for f in (tips if task.frame == "ee_*" else [task.frame]):
                    if not model.existFrame(f):
                        raise ControlError(f"level {i}: no frame {f!r} on this robot; chain tips are {tips}")
                    bound.append(CartesianTask(task, f, model.getFrameId(f)))
            self.levels.append(bound)
        # the references live in two stacked arrays that the compiled step reads; each task's
        # Reference is a view of its rows, so every change of a reference is made in place
        n_cart = len(self.cartesian_tasks)
        self._ref_pose, self._ref_motion = np.zeros((n_cart, 4, 4)), np.zeros((n_cart, 2, 6))
        self._integral = np.zeros((n_cart, 5, 6))  # per task: offset z, 1/T_i, limit, band, error (core.integrate)
        for k, t in enumerate(self.cartesian_tasks):
            t.reference = Reference(self._ref_pose[k], self._ref_motion[k, 0], self._ref_motion[k, 1])
            t.integral = self._integral[k]
        self._buffers = core.Buffers.of(n_cart, model.nv)
        self.avoidance = None
        if "self_collision" in self.spec.constraints:
            if robot.collision_shapes.too_many:
                log.warning("%s: self-collision avoidance is off: %d pairs of shapes, above the %d a 1 kHz step "
                            "can watch", robot.name, robot.collision_shapes.too_many, MAX_PAIRS)
            else:
                accelerations = self.limits.acceleration if self.limits.use_acceleration else np.full(model.nv, np.inf)
                self.avoidance = CollisionAvoidance(robot, self.spec.self_collision, start, self.period, accelerations)
        self._no_rows = np.zeros((0, model.nv)), np.zeros(0)
        sc = self.spec.self_collision
        self._damper = np.array([sc.influence, sc.safety, sc.gain, sc.braking])
        self._pack()
        self.hold(start)
        if not core.step.signatures:  # once per process, before a loop runs: compile (or load) the step
            core.check_daqp()
            self._solve(start, np.zeros(model.nv))
            core.integrate(np.zeros((0, 5, 6)), np.zeros((0, 9), np.int64), self.period)

    def _pack(self) -> None:
        """The stack's constants as the compiled step reads them (again after a change of gains)."""
        tasks = self.cartesian_tasks
        self._tasks_by_frame: dict[str, list[CartesianTask]] = {}
        for t in tasks:
            self._tasks_by_frame.setdefault(t.frame, []).append(t)
        self._frame_ids = [t.frame_id for t in tasks]
        cart_f, cart_i = np.zeros((len(tasks), 4, 6)), np.zeros((len(tasks), 9), np.int64)
        for k, t in enumerate(tasks):
            m = len(t.select)
            cart_f[k, 0, :m], cart_f[k, 1, :m], cart_f[k, 2, :m], cart_f[k, 3, :m] = t.k, t.gain_d, t.gain_k, t.root_w
            cart_i[k, :m], cart_i[k, 6:] = t.select, (m, t.free_twist, t.task_mass)
            self._integral[k, 1:4, :m] = t.integral_rate, t.integral_limit, t.integral_band
        postures = [t for level in self.levels for t in level if isinstance(t, PostureTask)]
        targets = np.array([t.target for t in postures], float).reshape(len(postures), len(self.robot.joints))
        for k, t in enumerate(postures):
            t.target = targets[k]  # a view: set_posture writes in place
        kinds, index, offsets = [], [], [0]
        for level in self.levels:
            for t in level:
                kinds.append(core.CARTESIAN if isinstance(t, CartesianTask) else core.POSTURE)
                index.append(tasks.index(t) if isinstance(t, CartesianTask) else postures.index(t))
            offsets.append(len(kinds))
        lim, j = self.limits, self.robot.joints
        law = self._friction if self._friction is not None else tuple(np.full(len(j), fill) for _, fill in FRICTION_TERMS)
        self._constants = (
            cart_f, cart_i, np.array([t.spec.damping_ratio for t in tasks], float),
            self._ref_pose, self._ref_motion, self._integral,
            targets,
            np.array([(t.spec.stiffness, t.spec.damping_ratio) for t in postures], float).reshape(len(postures), 2),
            np.array([t.root_w for t in postures], float).reshape(len(postures), len(self.robot.joints)),
            np.array([len(self.levels), *offsets, *kinds, *index], np.int64),
            np.array([lim.effort, lim.lower, lim.upper, lim.velocity, lim.acceleration, *law, lim.influence, lim.gain,
                      lim.velocity_time]),
            np.array([lim.use_position, lim.use_velocity, lim.use_acceleration, lim.use_torque,
                      self._friction is not None], np.int64),
        )

    def integrate(self, on: bool) -> None:
        """The Cartesian tasks' integral term on, from no offset, while a trajectory is followed
        that must be met against the joints' friction (a drawing); off, its offset kept until
        the next hold, where the arm is to be compliant."""
        if on:
            self._integral[:, 0] = 0.0
        self.integrating = on

    def hold(self, q: np.ndarray) -> None:
        """Cartesian references to the poses the frames have at q, at rest (no integral term)."""
        self.integrate(False)
        self._integral[:, 0] = 0.0
        pin.framesForwardKinematics(self.model, self.data, q)
        for task in self.cartesian_tasks:
            ref = task.reference
            ref.pose[:] = task.pose(self.data)
            ref.velocity[:] = 0.0
            ref.acceleration[:] = 0.0

    @property
    def cartesian_tasks(self) -> list[CartesianTask]:
        """Every Cartesian task, level by level."""
        return [t for level in self.levels for t in level if isinstance(t, CartesianTask)]

    @property
    def frames(self) -> list[str]:
        """The frames the Cartesian tasks act on."""
        return [t.frame for t in self.cartesian_tasks]

    def set_reference(self, frame: str, pose: np.ndarray, velocity=None, acceleration=None) -> None:
        """Desired pose of a frame in the base frame (4x4), velocity and acceleration (6, base axes)."""
        tasks = self._tasks_by_frame.get(frame)
        if not tasks:
            raise ControlError(f"no Cartesian task on frame {frame!r}; tasks act on {self.frames}")
        for t in tasks:
            ref = t.reference
            ref.pose[:] = pose
            ref.velocity[:] = 0.0 if velocity is None else velocity
            ref.acceleration[:] = 0.0 if acceleration is None else acceleration

    def track(self, frame: str, position, velocity, acceleration, rotation=None,
              angular_velocity=None, angular_acceleration=None) -> None:
        """Move a frame's reference in place (the fast path of a trajectory); without a
        rotation the orientation is held."""
        for task in self._tasks_by_frame[frame]:
            ref = task.reference
            ref.pose[:3, 3] = position
            ref.velocity[:3] = velocity
            ref.acceleration[:3] = acceleration
            if rotation is None:
                ref.velocity[3:] = 0.0
                ref.acceleration[3:] = 0.0
            else:
                ref.pose[:3, :3] = rotation
                ref.velocity[3:] = angular_velocity
                ref.acceleration[3:] = angular_acceleration

    def set_gains(self, stiffness, damping_ratio: float) -> None:
        """New Cartesian stiffness (6 values, as in the spec) and damping ratio for every
        Cartesian impedance task (position and pen-axis tasks keep theirs); references are
        kept. Ramp them from the caller to avoid a jump."""
        for level in self.levels:
            for i, t in enumerate(level):
                if isinstance(t, CartesianTask) and isinstance(t.source, CartesianImpedance):
                    spec = t.spec.model_copy(update={"stiffness": tuple(float(k) for k in stiffness),
                                                     "damping_ratio": float(damping_ratio)})
                    new = CartesianTask(spec, t.frame, t.frame_id)
                    new.reference = t.reference
                    level[i] = new
        self._pack()

    def gains(self) -> tuple[tuple[float, ...], float]:
        """Stiffness and damping ratio of the first Cartesian impedance task."""
        tasks = [t for t in self.cartesian_tasks if isinstance(t.source, CartesianImpedance)]
        if not tasks:
            return (), 0.0
        return tuple(tasks[0].spec.stiffness), tasks[0].spec.damping_ratio

    def set_posture(self, q: np.ndarray) -> None:
        """Joint configuration the posture tasks pull towards (in the null space of higher levels)."""
        for level in self.levels:
            for t in level:
                if isinstance(t, PostureTask):
                    t.target[:] = q

    def reference(self, frame: str) -> Reference:
        """The (first) reference of the task on `frame`: its arrays change in place."""
        return self._tasks_by_frame[frame][0].reference

    # the control law ------------------------------------------------------------------------
    def step(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Joint torques for the measured state; never NaN, never beyond the torque limits."""
        try:
            tau, reason = self._solve(q, v)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError) as e:
            tau, reason = None, f"numerical failure: {e}"
        if tau is not None:
            self.status.mode, self.status.reason = "qp", ""
            if self.integrating:
                core.integrate(self._integral, self._constants[1], self.period)
            return tau
        self.status.mode = "fallback"
        self.status.reason = reason
        self.status.fallbacks += 1
        return self.fallback(q, v)

    def problem(self, q: np.ndarray, v: np.ndarray) -> Problem:
        """The stack's QPs for this state: each level's rows, and the limits on δτ and q̈."""
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacements(model, data)
        M = data.M
        Minv = pin.computeMinverse(model, data, q)
        n = data.nle if self._friction is None else data.nle + self.friction(v)
        rows = []
        for level in self.levels:
            if len(level) == 1:
                rows.append(level[0].rows(model, data, q, v, M, Minv))
            else:
                parts = [t.rows(model, data, q, v, M, Minv) for t in level]
                rows.append((np.vstack([a for a, _ in parts]), np.concatenate([b for _, b in parts])))
        lower, upper = self.limits.bounds(q, v, n, self.period)
        Jd, d = self._avoid(q, v)
        if len(Jd):
            Minv, lower, upper = with_pairs(Minv, lower, upper, Jd, d, v, self.period, self._damper)
        return Problem(rows, Minv, lower, upper, n)

    def _avoid(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """J_d and d of the pairs of links near each other in this state (none without the constraint)."""
        if self.avoidance is None:
            return self._no_rows
        return self.avoidance.rows(self.model, self.data, q, v)

    def _solve(self, q: np.ndarray, v: np.ndarray):
        """(τ, "") or (None, why): Pinocchio's calls, then one call of the compiled step."""
        model, data, buf = self.model, self.data, self._buffers
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacements(model, data)
        Minv = pin.computeMinverse(model, data, q)
        for k, fid in enumerate(self._frame_ids):
            buf.J[k] = pin.getFrameJacobian(model, data, fid, _LWA)
            buf.acc[k] = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
            buf.pose[k] = data.oMf[fid].homogeneous
        Jd, d = self._avoid(q, v)
        tau, level, flag = core.step(q, v, data.M, Minv, data.nle, buf.J, buf.acc, buf.pose, *self._constants, Jd,
                                     d, self._damper, self.period, self.spec.priority_tolerance, core.QUADPROG, buf.problem,
                                     buf.result)
        if level:
            return None, "torque out of range" if level == -1 else level_failure(level, flag)
        return tau, ""

    def solve_in_python(self, q: np.ndarray, v: np.ndarray):
        """What `_solve` computes, as `problem` and qp.solve_levels say it in plain Python."""
        p = self.problem(q, v)
        sol = solve_levels(p.rows, p.accel_rows, p.lower, p.upper, self.spec.priority_tolerance)
        if not sol.ok:
            return None, sol.reason
        tau = sol.x + p.nle
        if not (np.abs(tau) <= self._effort_check).all():  # False on NaN too
            return None, "torque out of range"
        return np.clip(tau, -self.limits.effort, self.limits.effort), ""

    def friction(self, v: np.ndarray) -> np.ndarray:
        """The identified joint friction at speed v (smooth near zero speed; zero where not identified)."""
        if self._friction is None:
            return np.zeros_like(v)
        viscous, coulomb, stribeck, speed, offset = self._friction
        return friction_torque(viscous, coulomb, v, stribeck, speed, offset)

    def fallback(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Gravity compensation plus joint damping scaled by each joint's inertia."""
        return self.gravity_compensation(q, v, self.spec.fallback_damping)

    def gravity_compensation(self, q: np.ndarray, v: np.ndarray, damping: float) -> np.ndarray:
        """g(q) − damping·diag(M)·q̇, clipped to the torque limits (and never NaN)."""
        g = pin.computeGeneralizedGravity(self.model, self.data, q)
        M = pin.crba(self.model, self.data, q)
        tau = g - damping * np.diag(M) * v
        if self._friction is not None:
            tau = tau + self.friction(v)
        return np.clip(np.nan_to_num(tau), -self.limits.effort, self.limits.effort)


#: the friction law's terms the feedforward uses, in the kernel's order, and what a joint
#: without identified friction has (the load term needs the torque it is computing: left out)
FRICTION_TERMS = (("viscous", 0.0), ("coulomb", 0.0), ("stribeck", 0.0), ("stribeck_velocity", 1.0), ("offset", 0.0))


def warm_up() -> None:
    """Load the compiled kernels once per process (a few hundred ms from numba's cache),
    by binding a controller to a small robot: so that no timed phase pays for it."""
    from ..bus.backends import read_assembly
    from ..catalog import load_catalog
    from ..examples import load_example
    from ..model import build_robot

    catalog = load_catalog()
    reading = read_assembly(load_example("arm4_pen"), catalog)
    Controller(build_robot(reading.snapshot, catalog))

