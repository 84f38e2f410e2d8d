"""Trees: a task with several branches (a pen here, a gripper there) gets one chain per
branch, each on its own connector of one base.

The chains share nothing but the base, which does not move, so each branch's reach and
static torques are those of its own chain: every branch is searched as a serial task
(`search.search`), and the trees are the combinations of the branches' proposals, cheapest
first, that use one base module on distinct connectors, keep the task's limits, and in
which no branch touches another or an obstacle while it works (the others at home). The
result is the best tree among the branches' top proposals; it is exact when each branch's
search was and the first trees combined survive the collision check.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..assembly import Assembly, parse_assembly
from ..catalog import Catalog
from ..model.robot import assembled_robot
from .chain import forward, path_chain
from .collide import first_collision
from .evaluate import POSITION_TOL, Evaluation
from .search import DesignResult
from .space import Candidate
from .task import Task

LETTERS = "abc"


@dataclass(frozen=True)
class TreeCandidate:
    """One base and a serial chain per branch (the branches' order), each on its own connector."""

    base: str
    branches: tuple[Candidate, ...]

    @property
    def size(self) -> int:
        """Modules, the base counted once."""
        return 1 + sum(c.size - 1 for c in self.branches)

    @cached_property
    def key(self) -> str:
        """The chains' names, with the base once."""
        return self.base + " : " + " | ".join(c.key.split(".", 1)[1] for c in self.branches)

    def assembly(self, catalog: Catalog, name: str = "design") -> Assembly:
        """The assembly file: the base, then each branch's modules (labels a1…, tool_a, b1…)."""
        modules = [{"name": "base", "module": self.base}]
        for letter, c in zip(LETTERS, self.branches):
            chain = c.assembly(catalog).modules[1:]
            rename = {m.name: (f"tool_{letter}" if m.name == "tool" else f"{letter}{m.name[1:]}") for m in chain}
            rename["base"] = "base"
            modules += [{**m.model_dump(exclude={"serial"}), "name": rename[m.name], "parent": rename[m.parent]}
                        for m in chain]
        return parse_assembly({"name": name, "summary": f"proposed by plugwork design: {self.key}",
                               "modules": modules}, name)


def _objective(task: Task, base_mass: float, evs: tuple[Evaluation, ...]) -> float:
    if task.objective == "modules":
        return 1.0 + sum(e.objective - 1 for e in evs)
    if task.objective == "mass":
        return base_mass + sum(e.objective - base_mass for e in evs)
    if task.objective == "cost":
        return task.costs[evs[0].candidate.base] * (1 - len(evs)) + sum(e.objective for e in evs)
    return max(e.objective for e in evs)


def evaluate_tree(task: Task, catalog: Catalog, tc: TreeCandidate, evs: tuple[Evaluation, ...],
                  objective: float) -> Evaluation:
    """The tree built as discovery builds it: each branch's solutions put in the tree's q
    (the other branches at home), their TCPs checked against the points, then collisions."""
    assembly = tc.assembly(catalog)
    robot = assembled_robot(assembly, catalog, "design")
    index = {j.serial: k for k, j in enumerate(robot.joints)}
    labels = {m.name: assembly.serial_of(i) for i, m in enumerate(assembly.modules)}
    xyz = task.targets()[0]
    rows, ratio, start = [], np.zeros(robot.dof), 0
    for letter, c, e in zip(LETTERS, tc.branches, evs):
        serials = [labels[f"{letter}{i + 1}"] for i, p in enumerate(c.parts) if catalog.by_name(p.module).joint]
        cols = [index[s] for s in serials]
        chain = next(ch for ch in robot.chains if set(robot.dynamics.joint_names[k] for k in cols) <= set(ch.joints))
        kin = path_chain(robot, chain.tip)
        for q_branch in e.solutions:
            q = robot.q_home.copy()
            q[cols] = q_branch
            rows.append(q)
            _, T = forward(kin.placements, kin.kinds, kin.tcp, q[kin.joints])
            if np.linalg.norm(T[:3, 3] - xyz[start]) > POSITION_TOL:  # the branch is the chain it was searched as
                raise AssertionError(f"{tc.key}: branch {letter} does not reach its point {start} in the tree")
            start += 1
        ratio[cols] = e.torque_ratio
    q = np.array(rows)
    hit = first_collision(robot, q, task.obstacle_poses(), [o.box for o in task.obstacles])
    common = dict(mass=robot.mass, dof=robot.dof, reached=sum(e.reached for e in evs), points=len(q),
                  max_position_error_mm=max(e.max_position_error_mm for e in evs),
                  max_axis_error_deg=max(e.max_axis_error_deg for e in evs),
                  reach_margin_m=min(e.reach_margin_m for e in evs), joint_names=robot.dynamics.joint_names,
                  torque_ratio=tuple(ratio.tolist()), solutions=q)
    if hit:
        return Evaluation(tc, False, "collision", hit, objective, violation=1.0, **common)
    return Evaluation(tc, True, "ok", "", objective, violation=0.0, **common)


def combine(task: Task, catalog: Catalog, results: list[DesignResult], top: int, started: float) -> DesignResult:
    """The best trees made of the branches' proposals (see the module docstring)."""
    base_mass = {e.candidate.base: sum(b.mass for b in catalog.by_name(e.candidate.base).bodies)
                 for r in results for e in r.best}
    combos = []
    for evs in itertools.product(*(r.best for r in results)):
        bases = {e.candidate.base for e in evs}
        connectors = [e.candidate.connector for e in evs]
        if len(bases) != 1 or len(set(connectors)) != len(connectors):
            continue
        base = bases.pop()
        tc = TreeCandidate(base, tuple(e.candidate for e in evs))
        mass = sum(e.mass for e in evs) - (len(evs) - 1) * base_mass[base]
        if tc.size > task.limits.max_modules or mass > task.limits.max_mass_kg:
            continue
        combos.append((_objective(task, base_mass[base], evs), tc.size, round(mass, 9), tc.key, tc, evs))
    combos.sort(key=lambda c: c[:4])
    best, misses = [], []
    for objective, *_, tc, evs in combos:
        e = evaluate_tree(task, catalog, tc, evs, objective)
        (best if e.feasible else misses).append(e)
        if len(best) == top:
            break
    misses += [m for r in results for m in r.rejected]
    return DesignResult(
        best, misses[:5], "tree of " + "/".join(sorted({r.method for r in results})),
        int(np.prod([r.space_size for r in results], dtype=float)), sum(r.evaluated for r in results) + len(best) + len(misses),
        sum(r.pruned for r in results), all(r.exhaustive for r in results) and len(best) == top,
        any(r.budget_hit for r in results), time.perf_counter() - started,
        sum(r.evaluated for r in results))
