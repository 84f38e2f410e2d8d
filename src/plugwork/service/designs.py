"""The design assistant beside a running robot: one search at a time, evaluated in a
worker process so that the robot's loop keeps its interpreter, with its progress on the
stream and each proposal ready to be built on the simulated rig."""

from __future__ import annotations

import threading
import uuid
from dataclasses import dataclass
from typing import Callable

import yaml

from ..assembly import Assembly
from ..catalog import Catalog
from ..design import DesignResult, Task, check_task, design, parse_task
from ..design.report import assembly_yaml, report_json
from ..design.workers import LocalPool
from ..examples import TASKS, task_names
from .modes import Refused

#: a search sends its progress on the stream at most once per this many evaluations
PROGRESS_EVERY = 64


@dataclass
class DesignJob:
    """A finished search and the assemblies it proposes."""

    id: str
    task: Task
    result: DesignResult
    assemblies: list[Assembly]


def shipped_tasks() -> list[dict]:
    """The shipped tasks (name and YAML text), for the web app's task editor."""
    return [{"name": n, "yaml": (TASKS / f"{n}.yaml").read_text()} for n in task_names()]


def read_task(task: dict | None, text: str | None) -> Task:
    """A task from the API: a JSON object, or the text of a task file (YAML)."""
    if (task is None) == (text is None):
        raise Refused("give either task (an object) or task_yaml (a task file's text)", 422)
    if text is not None:
        try:
            task = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise Refused(f"task_yaml: not valid YAML: {e}", 422) from None
    return parse_task(task, "task")  # a TaskError names the field (the app answers 422)


class DesignDesk:
    """Searches for the service: refuses a second one while one runs."""

    def __init__(self, catalog: Catalog, announce: Callable[..., None]) -> None:
        self.catalog, self.announce = catalog, announce
        self.jobs: dict[str, DesignJob] = {}
        self._busy = threading.Lock()

    def run(self, task: Task, top: int, budget: int, method: str) -> dict:
        """Search (blocking: call it off the event loop); the report with every proposal's
        assembly, as modules and as file text."""
        if not self._busy.acquire(blocking=False):
            raise Refused("a design search is running; wait for its result", 409)
        try:
            job_id = uuid.uuid4().hex[:12]
            last = [-PROGRESS_EVERY]

            def progress(done: int, of: int, best) -> None:
                if done - last[0] >= PROGRESS_EVERY:
                    last[0] = done
                    self.announce(id=job_id, evaluated=done, budget=of,
                                  best=None if best is None else best.candidate.key)

            check_task(task, self.catalog)
            self.announce(id=job_id, evaluated=0, budget=budget, best=None)
            result = design(task, self.catalog, top=top, budget=budget, method=method, progress=progress,
                            pools=lambda t: LocalPool(t, self.catalog, 1))
            assemblies = [e.candidate.assembly(self.catalog, f"design_{i + 1}") for i, e in enumerate(result.best)]
            job = self.jobs[job_id] = DesignJob(job_id, task, result, assemblies)
            self.announce(id=job_id, evaluated=result.evaluated, budget=budget, done=True,
                          best=result.best[0].candidate.key if result.best else None)
            return self.describe(job)
        finally:
            self._busy.release()

    def describe(self, job: DesignJob) -> dict:
        """The API's answer: report.json's content, each proposal with its modules and file."""
        report = report_json(job.result, job.task, [f"design_{i + 1}.yaml" for i in range(len(job.assemblies))])
        for p, a, e in zip(report["proposals"], job.assemblies, job.result.best):
            p["modules_list"] = [m.model_dump() for m in a.modules]
            p["assembly_yaml"] = assembly_yaml(a)
            p["joint_names"] = list(e.joint_names)
            p["solutions"] = e.solutions.tolist()
            p["way_home"] = e.way_home.tolist() if e.way_home is not None else None
        xyz, axes, constrained = job.task.targets()
        targets = [{"position": p.tolist(), "axis": a.tolist() if c else None} for p, a, c in zip(xyz, axes, constrained)]
        return {"id": job.id, **report, "targets": targets}

    def proposal(self, job_id: str, rank: int) -> Assembly:
        """Proposal `rank` (1 = best) of a search."""
        job = self.jobs.get(job_id)
        if job is None:
            raise Refused(f"no design {job_id!r}", 404)
        if not 1 <= rank <= len(job.assemblies):
            raise Refused(f"design {job_id} has {len(job.assemblies)} proposal(s); rank {rank} is not one", 404)
        return job.assemblies[rank - 1]
