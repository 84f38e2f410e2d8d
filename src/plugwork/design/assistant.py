"""The design assistant's one entry point: a task in, the ranked proposals out, for a
serial chain or a tree, on the workers asked for."""

from __future__ import annotations

import time
from typing import Callable

from ..catalog import Catalog
from .search import DesignResult, Progress, search
from .space import design_space
from .task import Task
from .tree import combine
from .workers import Workers, workers

#: a tree combines this many of each branch's best (at least): more room for collisions between branches
BRANCH_TOP = 8


def check_task(task: Task, catalog: Catalog, source: str = "task") -> None:
    """Every module the task (each branch of it) names is in the catalog and fits its role;
    raises TaskError naming `source` and the field."""
    for t in task.branch_tasks() or [task]:
        design_space(t, catalog, source)


def design(task: Task, catalog: Catalog, *, top: int = 5, budget: int = 3000, method: str = "auto",
           pools: Callable[[Task], Workers] | None = None, progress: Progress | None = None,
           source: str = "task") -> DesignResult:
    """The `top` best assemblies for `task`. `pools(task)` gives the workers a (branch)
    search runs on (default: this process); `budget` is per branch for a tree. The task is
    checked (`check_task`) before any worker starts."""
    check_task(task, catalog, source)
    pools = pools or (lambda t: workers(t, catalog))
    if not task.branches:
        pool = pools(task)
        try:
            return search(task, catalog, top=top, budget=budget, method=method, pool=pool, progress=progress)
        finally:
            pool.close()
    started = time.perf_counter()
    results = []
    for branch in task.branch_tasks():
        pool = pools(branch)
        try:
            results.append(search(branch, catalog, top=max(top, BRANCH_TOP), budget=budget, method=method, pool=pool,
                                  progress=progress))
        finally:
            pool.close()
    return combine(task, catalog, results, top, started)
