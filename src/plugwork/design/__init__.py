"""From task to robot: which assemblies of the catalog's modules do what a person needs.

A task (`task.Task`: points or sheets for the TCP, a tool, a payload, obstacles, limits,
an objective) goes in; `design` returns the best assemblies, each as an assembly file
(`report.write_report`). The search (`search.search`) looks through serial chains of the
catalog's joints and links, judging each (`evaluate.Evaluator`) by the model discovery
would build; a task with branches gets trees, one chain per branch (`tree`). Evaluation
runs in this process, a local pool or on Ray (`workers.workers`).
"""

from .assistant import check_task, design
from .evaluate import Evaluation, Evaluator
from .report import write_report
from .search import DesignResult, search
from .space import Candidate, Part, design_space
from .task import Task, load_task, parse_task
from .workers import workers

__all__ = ["check_task", "design", "Candidate", "DesignResult", "Evaluation", "Evaluator", "Part", "Task", "design_space", "load_task",
           "parse_task", "search", "workers", "write_report"]
