"""The search: exact where the space is small, a beam where it is not.

Exhaustive: when the objective is known before evaluation (modules, mass, cost, each only
growing as a chain grows) candidates come off a heap cheapest first, so the search stops
as soon as the K best are found and no cheaper candidate is left: the top K of the whole
space, ties broken by name. For torque_margin every candidate is evaluated.

Beam: chains grow one module at a time; at each length every kept chain is tried with
every part, each child's IK starting from its parent's solutions, and the `beam` chains
closest to meeting the task (their violation) are kept. Measured against brute force on
the benchmark task (bench/design.py) it finds the optimum in a few per cent of the
evaluations; a fixed order and no randomness make it repeatable.

Candidates that a bound rules out (mass, reach, joints) are counted as pruned and not
built. Evaluation goes through `Workers` a batch at a time. A candidate's IK starts from
its parent's solutions (`parent`), and a batch never holds a candidate with its parent,
so each evaluation depends on the candidate alone and the result on neither the number of
workers nor the batch size.
"""

from __future__ import annotations

import heapq
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..catalog import Catalog
from .evaluate import Evaluation, Evaluator
from .space import Candidate, Part, Space
from .task import Task
from .workers import InProcess, Workers

BATCH = 64  # candidates per round of the exhaustive search
BEAM = 16
METHODS = ("auto", "exhaustive", "beam")


@dataclass
class DesignResult:
    """The ranked proposals and how the search got them."""

    best: list[Evaluation]  # feasible, best first
    rejected: list[Evaluation]  # the closest misses, closest first, with their reasons
    method: str
    space_size: int
    evaluated: int
    pruned: int
    exhaustive: bool  # the whole space was covered: `best` is the true top K
    budget_hit: bool
    seconds: float
    evaluations_to_best: int = 0  # evaluations done when the final best was first seen
    #: each new best: (evaluations so far, its objective, seconds from the start to the batch that brought it)
    history: list[tuple[int, float, float]] = field(default_factory=list)

    @property
    def pruned_fraction(self) -> float:
        """Candidates ruled out by a bound, of all the search looked at."""
        seen = self.evaluated + self.pruned
        return self.pruned / seen if seen else 0.0


Progress = Callable[[int, int, "Evaluation | None"], None]


def parent(c: Candidate) -> Candidate:
    """The chain one part shorter, with the same tool: its solutions start `c`'s IK, so a
    candidate's evaluation depends on nothing but the candidate (its parent's on its own
    parent's, and so on), whichever search or worker evaluates it."""
    return Candidate(c.base, c.connector, c.parts[:-1], c.tool)


class _Run:
    """The bookkeeping both searches share: batches, warm starts, the ranking."""

    def __init__(self, task: Task, catalog: Catalog, pool: Workers, top: int, budget: int, progress: Progress | None):
        self.task, self.pool, self.top, self.budget, self.progress = task, pool, top, budget, progress
        self.judge = Evaluator(task, catalog)  # bounds and objectives, here; evaluation in `pool`
        self.space: Space = self.judge.space
        self.feasible: list[Evaluation] = []
        self.misses: list[Evaluation] = []
        self.solutions: dict[str, np.ndarray] = {}
        self.evaluated = self.pruned = self.to_best = 0
        self.history: list[tuple[int, float, float]] = []
        self.started = time.perf_counter()

    @property
    def left(self) -> int:
        return self.budget - self.evaluated

    def kth(self) -> float:
        """The objective the K-th best distinct robot must beat (inf while fewer are known)."""
        best = self.distinct()
        if len(best) < self.top:
            return float("inf")
        return best[self.top - 1].rank[1]

    def distinct(self) -> list[Evaluation]:
        """The feasible candidates best first, one per robot (Space.robot)."""
        seen, out = set(), []
        for e in sorted(self.feasible, key=lambda e: e.rank):
            robot = self.space.robot(e.candidate)
            if robot not in seen:
                seen.add(robot)
                out.append(e)
        return out

    def warm(self, c: Candidate) -> np.ndarray | None:
        """The solutions of the chain one part shorter (its parent), if it was evaluated."""
        return self.solutions.get(parent(c).key) if c.parts else None

    def run(self, batch: list[Candidate], *, prune: bool = True) -> list[Evaluation]:
        """Evaluate a batch, those a bound rules out (`prune`; else only the task's limits)
        aside; every result is recorded."""
        out: list[Evaluation | None] = []
        todo = []
        for c in batch:
            why, margin = self.judge.bounds(c) if prune else (self.judge.limits(c), float("nan"))
            if why:
                self.pruned += 1
                out.append(self.judge.ruled_out(c, why, margin))
            else:
                todo.append((c, self.warm(c)))
                out.append(None)
        results = iter(self.pool.map(todo)) if todo else iter(())
        done = [e if e is not None else next(results) for e in out]
        for e in done:
            if e.stage == "bounds":
                self.misses.append(e)  # reported only when nothing closer was evaluated
                continue
            self.evaluated += 1
            self.solutions[e.candidate.key] = e.solutions
            if e.feasible and (not self.feasible or e.rank < self.best_rank()):
                self.to_best = self.evaluated  # counted in evaluation order, whatever the batch
                self.history.append((self.evaluated, e.objective, time.perf_counter() - self.started))
            (self.feasible if e.feasible else self.misses).append(e)
        if self.progress:
            best = min(self.feasible, key=lambda e: e.rank) if self.feasible else None
            self.progress(self.evaluated, self.budget, best)
        return done

    def best_rank(self):
        return min((e.rank for e in self.feasible), default=None)

    def result(self, method: str, exhaustive: bool) -> DesignResult:
        best = self.distinct()[: self.top]
        misses = sorted(self.misses, key=lambda e: e.guide)[:5]
        return DesignResult(best, misses, method, self.space.size(), self.evaluated, self.pruned, exhaustive,
                            self.left <= 0, time.perf_counter() - self.started, self.to_best, self.history)


def _exhaustive(r: _Run) -> bool:
    """Cheapest first off a heap (monotone objectives), or every candidate (torque_margin).
    True when the space was covered (within the budget)."""
    s, task = r.space, r.task
    monotone = task.objective != "torque_margin"
    value = r.judge.objective if monotone else (lambda c: c.size)
    cheapest = min(s.tools, key=lambda t: (value(Candidate(s.bases[0][0], "", (), t)), t))
    lightest = min(s.mass[t.module] for t in s.tools)
    heap: list[tuple] = []

    def push(c: Candidate, complete: bool) -> None:  # equal values: shorter (parents) first
        heapq.heappush(heap, (value(c), c.size, not complete, c.key, c))

    for base, connector in s.bases:
        start = Candidate(base, connector, (), cheapest)
        for p in s.parts:
            push(start.extended(p), False)
    max_mass = task.limits.max_mass_kg
    while heap:
        batch: list[Candidate] = []
        keys: set[str] = set()
        kth = r.kth()  # changes only once a batch is evaluated
        while heap and len(batch) < BATCH:
            if monotone and heap[0][0] > kth:
                break
            if not heap[0][2] and parent(heap[0][-1]).key in keys:
                break  # its parent's solutions are not known yet: the next batch
            *_, prefix, _, c = heapq.heappop(heap)
            if not prefix:
                batch.append(c)
                keys.add(c.key)
                continue
            if r.judge.mass(c) - s.mass[c.tool.module] + lightest > max_mass:  # and heavier with any tool
                continue
            for t in s.tools:
                push(c.with_tool(t), True)
            if len(c.parts) < s.max_parts:
                for p in s.parts:
                    push(c.extended(p), False)
        if not batch:
            break
        if r.left < len(batch):
            r.run(batch[: max(r.left, 0)])
            return False
        r.run(batch)
    return True


def _beam(r: _Run, width: int) -> bool:
    """Grow the `width` chains closest to the task, one part at a time."""
    s = r.space
    level = [Candidate(b, c, (p,), t) for b, c in s.bases for p in s.parts for t in s.tools]
    while level:
        kth = r.kth()
        if r.task.objective != "torque_margin" and min(r.judge.objective(c) for c in level) > kth:
            return False
        if r.left <= 0:
            return False
        results = r.run(level[: r.left], prune=False)  # a level at once: its parents are all known
        growing = [e for e in results if e.candidate.size < r.task.limits.max_modules
                   and r.judge.mass(e.candidate) < r.task.limits.max_mass_kg]
        keep: dict[str, Evaluation] = {}
        for e in sorted(growing, key=lambda e: e.guide):  # a chain counts once, with its best tool
            chain = Candidate(e.candidate.base, e.candidate.connector, e.candidate.parts, Part("")).key
            keep.setdefault(chain, e)
            if len(keep) == width:
                break
        children: dict[str, Candidate] = {}
        for e in keep.values():
            for child in _grown(e.candidate, s):
                children.setdefault(child.key, child)
        level = list(children.values())
    return False


def _grown(c: Candidate, s: Space):
    """One more part at the end of the chain, or just before its last part (the paper's
    5-DOF arm is the 4-DOF one with a joint put in before the wrist), with every tool."""
    for at in sorted({len(c.parts), max(len(c.parts) - 1, 0)}, reverse=True):
        for p in s.parts:
            parts = (*c.parts[:at], p, *c.parts[at:])
            for t in s.tools:
                yield Candidate(c.base, c.connector, parts, t)


def search(task: Task, catalog: Catalog, *, top: int = 5, budget: int = 3000, method: str = "auto",
           beam: int = BEAM, pool: Workers | None = None, progress: Progress | None = None) -> DesignResult:
    """The K best assemblies for `task` from `catalog`'s modules (see the module docstring).
    `method` auto: exhaustive when the space holds no more candidates than `budget`."""
    if method not in METHODS:
        raise ValueError(f"method {method!r}: one of {METHODS}")
    own = pool is None
    pool = pool or InProcess(task, catalog)
    try:
        r = _Run(task, catalog, pool, top, budget, progress)
        if method == "auto":
            method = "exhaustive" if r.space.size() <= budget else "beam"
        covered = _exhaustive(r) if method == "exhaustive" else _beam(r, beam)
        return r.result(method, covered)
    finally:
        if own:
            pool.close()
