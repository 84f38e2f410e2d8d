"""Where candidates are evaluated: in this process, a local process pool, or a Ray cluster.

Evaluation is a pure function of (candidate, warm start, task, catalog), so every place
gives the same answers; the search hands over batches in a fixed order and reads the
results back in that order, and the result does not depend on how many workers there are.
Each worker loads the compiled kernels and builds its `Evaluator` (the task's points, the
catalog) once, and keeps it.
"""

from __future__ import annotations

import os
import time
import uuid
from concurrent.futures import ProcessPoolExecutor
from typing import Protocol, Sequence

import numpy as np

from ..catalog import Catalog
from ..errors import PlugworkError
from ..runtime.priority import ordinary_priority
from .chain import warm_up
from .evaluate import Evaluation, Evaluator
from .space import Candidate
from .task import Task

Item = tuple[Candidate, np.ndarray | None]
STARTUP_S = 120.0  # a first run on a machine compiles the kernels in every worker
RAY_HINT = "Ray is not installed: pip install 'plugwork[cluster]' (or pip install ray)"


class Workers(Protocol):
    """Evaluates a batch, results in the batch's order."""

    count: int

    def map(self, items: Sequence[Item]) -> list[Evaluation]:
        """`Evaluator.evaluate` of every (candidate, warm start), in order."""

    def close(self) -> None:
        """Release the workers."""


class InProcess:
    """No workers: the search's own process evaluates."""

    def __init__(self, task: Task, catalog: Catalog) -> None:
        warm_up()
        self.evaluator, self.count = Evaluator(task, catalog), 1

    def map(self, items: Sequence[Item]) -> list[Evaluation]:
        """Evaluate in order."""
        return [self.evaluator.evaluate(c, w) for c, w in items]

    def close(self) -> None:
        """Nothing to release."""


_worker: Evaluator | None = None  # a pool process's evaluator, made by its initializer


def _start(task: Task, catalog: Catalog) -> None:
    global _worker
    ordinary_priority()  # the service's raised priority is not a search's
    warm_up()
    _worker = Evaluator(task, catalog)


def _pid(_: int) -> int:
    time.sleep(0.05)  # long enough for the next one to go to another worker
    return os.getpid()


def _run(items: Sequence[Item]) -> list[Evaluation]:
    return [_worker.evaluate(c, w) for c, w in items]


def _chunks(items: Sequence[Item], n: int) -> list[Sequence[Item]]:
    size = max(1, -(-len(items) // n))
    return [items[i:i + size] for i in range(0, len(items), size)]


class LocalPool:
    """`count` processes of this machine (spawned: safe beside the service's threads), all
    started before it returns, so that a search's first batch does not wait for imports."""

    def __init__(self, task: Task, catalog: Catalog, count: int) -> None:
        import multiprocessing

        self.count = count
        self.pool = ProcessPoolExecutor(count, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_start, initargs=(task, catalog))
        seen: set[int] = set()
        end = time.monotonic() + STARTUP_S
        while len(seen) < count and time.monotonic() < end:  # every worker up (imports, kernels) before any search
            seen |= set(self.pool.map(_pid, range(count)))

    def map(self, items: Sequence[Item]) -> list[Evaluation]:
        """Eight chunks per worker (a worker that drew quick candidates takes another), results in order."""
        out: list[Evaluation] = []
        for part in self.pool.map(_run, _chunks(items, 8 * self.count)):
            out.extend(part)
        return out

    def close(self) -> None:
        """Stop the processes."""
        self.pool.shutdown(cancel_futures=True)


class RayWorkers:
    """Tasks on a Ray cluster: `address` "auto" starts (or finds) a local Ray, any other
    joins that cluster. The task and the catalog are put in Ray's object store once."""

    def __init__(self, task: Task, catalog: Catalog, address: str) -> None:
        try:
            import ray
        except ImportError:
            raise PlugworkError(RAY_HINT) from None
        self.ray = ray
        if not ray.is_initialized():
            kwargs = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
            if address == "auto":
                ray.init(num_cpus=os.cpu_count(), **kwargs)
            else:
                ray.init(address=address, **kwargs)
        self.count = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.context = ray.put((uuid.uuid4().hex, task, catalog))
        self.remote = ray.remote(_ray_batch)

    def map(self, items: Sequence[Item]) -> list[Evaluation]:
        """A few batches per CPU of the cluster, results in order."""
        refs = [self.remote.remote(self.context, list(part)) for part in _chunks(items, 4 * self.count)]
        out: list[Evaluation] = []
        for part in self.ray.get(refs):
            out.extend(part)
        return out

    def close(self) -> None:
        """Leave the cluster running (a local one stops with this process)."""


_ray_evaluators: dict = {}


def _ray_batch(context, items):
    token, task, catalog = context  # a Ray worker keeps the evaluator of the search it last served
    ev = _ray_evaluators.get(token)
    if ev is None:
        _ray_evaluators.clear()
        warm_up()
        ev = _ray_evaluators[token] = Evaluator(task, catalog)
    return [ev.evaluate(c, w) for c, w in items]


def workers(task: Task, catalog: Catalog, count: int = 1, ray: str | None = None) -> Workers:
    """The evaluators a search runs on: Ray when `ray` names a cluster, else `count` local processes."""
    if ray is not None:
        return RayWorkers(task, catalog, ray)
    if count < 1:
        raise PlugworkError(f"--workers {count}: give 1 or more")
    return InProcess(task, catalog) if count == 1 else LocalPool(task, catalog, count)
