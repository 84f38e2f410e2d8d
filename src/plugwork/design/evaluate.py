"""Judging one candidate against a task: a pure function of (candidate, task, catalog).

Cheapest first: bounds that need no model (mass, a reach bound from the modules' lengths,
enough joints for the points' spread: none for one point, one if they share a plane, else two), then the model discovery would build from the
candidate's assembly, inverse kinematics at every point (position within 1 mm, tool axis
within 1°, joints inside their limits), the static torque at each solution (gravity and
payload, within `torque_margin` of each effort limit), self-collision and obstacle
collision at the solutions, and last a collision-free way from the home pose to the first
point (design.path): a robot that cannot get to its task from where it starts is no proposal. A failed candidate still gets a `violation` (how far
it is from meeting the task), which guides the heuristic search.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..catalog import Catalog
from ..model.robot import RobotModel, assembled_robot
from .chain import SerialChain, serial_chain, solve_ik, static_torque
from .collide import Collider
from .path import home_path
from .space import Candidate, Space, design_space
from .task import Task

POSITION_TOL = 1e-3  # m: what the task asks
AXIS_TOL = np.radians(1.0)
SOLVER_POSITION_TOL = 2e-4  # the solver stops well inside, so an independent check agrees
SOLVER_AXIS_TOL = np.radians(0.2)
LIMIT_MARGIN = 0.02  # rad (m): solutions stay this far inside the joint limits
ITERATIONS = 150
RESTARTS = 2  # seeded random starts after the warm start and home have failed
GIVE_UP = 3  # failed points after which the others get one start


@dataclass(frozen=True)
class Evaluation:
    """What a candidate does on the task; `stage` says where it stopped."""

    candidate: Candidate
    feasible: bool
    stage: str  # bounds | reach | torque | collision | path | ok
    reason: str
    objective: float  # lower is better (torque_margin: the worst torque ratio)
    mass: float
    dof: int
    violation: float = float("inf")  # 0 when feasible
    reached: int = 0
    points: int = 0
    max_position_error_mm: float = float("nan")
    max_axis_error_deg: float = float("nan")
    reach_margin_m: float = float("nan")
    joint_names: tuple[str, ...] = ()
    torque_ratio: tuple[float, ...] = ()  # worst |τ| / effort per joint over the points
    solutions: np.ndarray | None = field(default=None, repr=False, compare=False)  # (points, dof), task order
    #: the corners of the way from the home pose to point 0's solution (straight lines between them)
    way_home: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def rank(self) -> tuple:
        """Sort key: feasible first, then the objective, fewer modules, less mass, the name."""
        c = self.candidate
        return (not self.feasible, self.objective, c.size, round(self.mass, 9), c.key)

    @property
    def guide(self) -> tuple:
        """Sort key of the heuristic: the closest to feasible first."""
        return (self.violation, self.objective, self.candidate.size, self.candidate.key)

    def summary(self) -> dict:
        """The report's entry (no arrays)."""
        return {
            "assembly": self.candidate.key, "feasible": self.feasible, "stage": self.stage, "reason": self.reason,
            "objective": self.objective, "modules": self.candidate.size, "dof": self.dof,
            "mass_kg": round(self.mass, 4), "reached": self.reached, "points": self.points,
            "max_position_error_mm": _num(self.max_position_error_mm), "max_axis_error_deg": _num(self.max_axis_error_deg),
            "reach_margin_m": _num(self.reach_margin_m), "violation": _num(self.violation),
            "worst_torque_ratio": dict(zip(self.joint_names, (round(r, 4) for r in self.torque_ratio))),
        }


def _num(x: float):
    return None if not np.isfinite(x) else round(float(x), 6)


def path_order(points: np.ndarray) -> np.ndarray:
    """Nearest neighbour from the first point: each IK starts from a close solution."""
    n = len(points)
    order, left = [0], set(range(1, n))
    while left:
        last = points[order[-1]]
        nxt = min(left, key=lambda k: (float(np.sum((points[k] - last) ** 2)), k))
        order.append(nxt)
        left.remove(nxt)
    return np.array(order)


def _span(desc) -> float:
    """An upper bound of the distance from the module's input to its output (or TCP)."""
    outs = [np.linalg.norm(c.pose.xyz) for c in desc.outputs] + ([np.linalg.norm(desc.tcp.pose.xyz)] if desc.tcp else [])
    far = max(outs, default=0.0)
    return far + (np.linalg.norm(desc.joint.origin.xyz) if desc.joint else 0.0)


class Evaluator:
    """The task's fixed numbers, worked out once per process: the bounds (`bounds`) and the
    evaluation (`evaluate`) of a candidate."""

    def __init__(self, task: Task, catalog: Catalog) -> None:
        self.task, self.catalog = task, catalog
        self.space: Space = design_space(task, catalog)
        self.xyz, self.axes, self.constrained = task.targets()
        self.order = path_order(self.xyz)
        self.gravity = task.gravity()
        centred = self.xyz - self.xyz.mean(axis=0)
        s = np.linalg.svd(centred, compute_uv=False) if len(self.xyz) > 1 else np.zeros(1)
        self.spread = int(np.sum(s > 1e-6))  # 0 a point, 1 a line, 2 a plane, 3 a volume
        # one joint moves the TCP on a circle or a line (both planar); points off one plane need two
        self.needs = 0 if self.spread == 0 else 1 if self.spread < 3 else 2
        self.spans: dict[str, float] = {}
        self.obstacles = task.obstacle_poses()

    def span(self, name: str) -> float:
        """`_span` of a module, cached."""
        if name not in self.spans:
            self.spans[name] = _span(self.catalog.by_name(name))
        return self.spans[name]

    def limits(self, c: Candidate) -> str:
        """Why no chain that starts like `c` can be used ('' if it may): the task's limits,
        and connectors that do not mate (gender, type, size)."""
        up = self.catalog.by_name(c.base).connector(c.connector)
        for i, p in enumerate((*c.parts, c.tool)):
            desc = self.catalog.by_name(p.module)
            if not up.mates_with(desc.input):
                return f"{p.module}'s input does not mate with the connector before it (module {i + 1})"
            up = desc.outputs[0] if desc.outputs else None
        mass = self.mass(c)
        if mass > self.task.limits.max_mass_kg:
            return f"mass {mass:.2f} kg above the limit of {self.task.limits.max_mass_kg} kg"
        if c.size > self.task.limits.max_modules:
            return f"{c.size} modules, more than {self.task.limits.max_modules}"
        return ""

    def reach_margin(self, c: Candidate) -> float:
        """The chain's length (an upper bound of its reach) beyond the farthest point (m)."""
        mount = np.array(self.catalog.by_name(c.base).connector(c.connector).pose.xyz)
        reach = sum(self.span(p.module) for p in c.parts) + self.span(c.tool.module)
        return reach - float(np.max(np.linalg.norm(self.xyz - mount, axis=1)))

    def bounds(self, c: Candidate) -> tuple[str, float]:
        """Why the candidate cannot meet the task, without building it ('' if it may), and
        its reach margin."""
        margin = self.reach_margin(c)
        why = self.limits(c)
        if why:
            return why, margin
        joints = sum(1 for p in c.parts if self.catalog.by_name(p.module).joint is not None)
        if joints < self.needs:
            return f"{joints} joint(s) cannot reach points that span {self.spread} dimension(s)", margin
        if margin < 0:
            return f"the farthest point is {-margin * 1e3:.0f} mm beyond the chain's length", margin
        return "", margin

    def mass(self, c: Candidate) -> float:
        """Every module's mass (kg)."""
        m = self.space.mass
        return m[c.base] + sum(m[p.module] for p in c.parts) + m[c.tool.module]

    def objective(self, c: Candidate) -> float:
        """The objective where it is known before any evaluation (not torque_margin)."""
        return self.space.cost(self.task, c)

    def robot(self, c: Candidate) -> RobotModel:
        """The model `plugwork discover` builds from the candidate's assembly file."""
        return assembled_robot(c.assembly(self.catalog), self.catalog, "design")

    def ruled_out(self, c: Candidate, why: str, margin: float = float("nan")) -> Evaluation:
        """The evaluation of a candidate a bound rules out."""
        return Evaluation(c, False, "bounds", why, self.objective(c) if self.task.objective != "torque_margin"
                          else float("inf"), self.mass(c), 0, reach_margin_m=margin, points=len(self.xyz))

    def evaluate(self, c: Candidate, warm: np.ndarray | None = None) -> Evaluation:
        """Build `c` and judge it at every point (no bounds first: the search has checked
        those it wanted). `warm`: a neighbouring candidate's solutions (points × its DOF),
        the first joints of which start this one's IK."""
        mass = self.mass(c)
        known = self.task.objective != "torque_margin"
        pre = self.objective(c) if known else float("inf")
        margin = self.reach_margin(c)
        robot = self.robot(c)
        chain = serial_chain(robot, robot.chains[0].tip)
        q, pos_err, ang_err = self._solve(chain, warm)
        reached = (pos_err <= POSITION_TOL) & (ang_err <= AXIS_TOL)
        violation = float(np.sum(np.maximum(pos_err - POSITION_TOL, 0) / 0.01 + np.maximum(ang_err - AXIS_TOL, 0) / 0.1))
        tau = np.array([static_torque(chain.placements, chain.kinds, chain.tcp, chain.masses, chain.levers, qk,
                                      self.gravity, self.task.payload_kg) for qk in q]).reshape(len(q), chain.dof)
        ratio = np.abs(tau) / chain.effort if chain.dof else np.zeros((len(q), 0))
        worst = ratio.max(axis=0) if len(q) else np.zeros(chain.dof)
        limit = self.task.limits.torque_margin
        violation += float(np.sum(np.maximum(ratio - limit, 0)))
        common = dict(mass=mass, dof=chain.dof, reached=int(reached.sum()), points=len(q),
                      max_position_error_mm=float(pos_err.max() * 1e3), max_axis_error_deg=float(np.degrees(ang_err.max())),
                      reach_margin_m=margin, joint_names=robot.dynamics.joint_names, torque_ratio=tuple(worst.tolist()),
                      solutions=q)
        objective = pre if known else float(worst.max(initial=0.0))
        if not reached.all():
            k = int(np.argmax(~reached))
            p = self.xyz[k]
            why = (f"point {k} ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m out of reach: {pos_err[k] * 1e3:.1f} mm away"
                   + (f", tool axis off by {np.degrees(ang_err[k]):.1f} deg" if self.constrained[k] else ""))
            return Evaluation(c, False, "reach", why, objective, violation=violation, **common)
        if worst.max(initial=0.0) > limit:
            j = int(np.argmax(worst))
            why = (f"joint {robot.dynamics.joint_names[j]} needs {worst[j] * 100:.0f} % of its effort limit "
                   f"({chain.effort[j]:.0f} N m), more than {limit * 100:.0f} %")
            return Evaluation(c, False, "torque", why, objective, violation=violation, **common)
        collider = Collider(robot, self.obstacles, [o.box for o in self.task.obstacles])
        n, hit = collider.first(q)
        if hit:
            return Evaluation(c, False, "collision", f"{hit} at point {n}", objective, violation=1.0, **common)
        lower, upper = chain.lower + LIMIT_MARGIN, chain.upper - LIMIT_MARGIN
        way, why = home_path(collider, np.clip(chain.home, lower, upper), q[0], lower, upper, self.task.seed)
        if way is None:
            return Evaluation(c, False, "path", f"no way from the home pose to point 0: {why}", objective,
                              violation=1.0, **common)
        return Evaluation(c, True, "ok", "", objective, violation=0.0, way_home=np.array(way), **common)

    def _solve(self, chain: SerialChain, warm: np.ndarray | None):
        """IK along the task's path. Each point starts from the previous solution, then the
        neighbour's, then home, then seeded random poses; once a few points have failed
        the rest get the first start only (a candidate that far off is only being ranked)."""
        n, dof = len(self.xyz), chain.dof
        lower, upper = chain.lower + LIMIT_MARGIN, chain.upper - LIMIT_MARGIN
        home = np.clip(chain.home, lower, upper)
        q = np.zeros((n, dof))
        pos_err, ang_err = np.full(n, np.inf), np.full(n, np.inf)
        previous, failed = None, 0
        for k in self.order:
            best = None
            for q0 in self._starts(k, previous, warm, home, lower, upper, failed < GIVE_UP):
                qk, e, a, ok = solve_ik(chain.placements, chain.kinds, chain.tcp, lower, upper, q0, self.xyz[k],
                                        self.axes[k], not self.constrained[k], ITERATIONS, SOLVER_POSITION_TOL,
                                        SOLVER_AXIS_TOL, 1e-3)
                if best is None or e / POSITION_TOL + a / AXIS_TOL < best[1] / POSITION_TOL + best[2] / AXIS_TOL:
                    best = (qk, e, a)
                if e <= POSITION_TOL and a <= AXIS_TOL:
                    break
            q[k], pos_err[k], ang_err[k] = best
            if best[1] <= POSITION_TOL and best[2] <= AXIS_TOL:
                previous = best[0]
            else:
                failed += 1
        return q, pos_err, ang_err

    def _starts(self, k, previous, warm, home, lower, upper, all_of_them: bool):
        if previous is not None:
            yield previous
            if not all_of_them:
                return
        if warm is not None:
            w = home.copy()
            m = min(len(home), warm.shape[1])
            w[:m] = warm[k, :m]
            yield w
        yield home
        if all_of_them:
            rng = np.random.default_rng((self.task.seed, k))
            for _ in range(RESTARTS):
                yield rng.uniform(lower, upper)

