"""What `plugwork design` hands back: one assembly file per proposal, and a report."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from ..catalog import Catalog
from ..documents import write_all
from .search import DesignResult
from .task import Task


def assembly_yaml(assembly) -> str:
    """An assembly as the shipped examples are written: one flow mapping per module."""
    lines = [f"name: {assembly.name}", f"summary: {json.dumps(assembly.summary)}", "modules:"]
    for m in assembly.modules:
        fields = {k: v for k, v in m.model_dump().items() if v is not None and not (k == "omega_deg" and v == 0)}
        lines.append("  - " + yaml.safe_dump(fields, default_flow_style=True, sort_keys=False, width=1000).strip())
    return "\n".join(lines) + "\n"


def report_json(result: DesignResult, task: Task, files: list[str]) -> dict:
    """report.json: the ranking, the closest misses with their reasons, how the search went."""
    return {
        "objective": task.objective,
        "method": result.method,
        "exhaustive": result.exhaustive,
        "budget_hit": result.budget_hit,
        "space_size": result.space_size,
        "evaluated": result.evaluated,
        "pruned": result.pruned,
        "pruned_fraction": round(result.pruned_fraction, 4),
        "evaluations_to_best": result.evaluations_to_best,
        "seconds": round(result.seconds, 3),
        "proposals": [{"rank": i + 1, "file": f, **e.summary()} for i, (e, f) in enumerate(zip(result.best, files))],
        "rejected": [e.summary() for e in result.rejected],
    }


def table(report: dict) -> str:
    """The report for a person: the proposals, then why the closest misses failed."""
    head = f"{'#':>2} {'modules':>7} {'DOF':>3} {'mass kg':>8} {'objective':>9} {'worst τ':>8} {'reach m':>8}  assembly"
    rows = [head, "-" * len(head)]
    for p in report["proposals"]:
        worst = max(p["worst_torque_ratio"].values(), default=0.0)
        rows.append(f"{p['rank']:>2} {p['modules']:>7} {p['dof']:>3} {p['mass_kg']:>8.2f} {p['objective']:>9.4g} "
                    f"{worst * 100:>7.0f}% {p['reach_margin_m'] or 0:>8.3f}  {p['assembly']}")
    if not report["proposals"]:
        rows.append("   no assembly of the pool meets the task within the limits searched")
    if report["rejected"]:
        rows.append("closest misses:")
        rows.extend(f"   {r['assembly']}: {r['reason']}" for r in report["rejected"])
    how = "the whole space" if report["exhaustive"] else "budget spent" if report["budget_hit"] else "heuristic"
    rows.append(f"{report['method']} search ({how}): {report['evaluated']} evaluated, {report['pruned']} pruned by bounds, "
                f"of {report['space_size']:.3g} candidates, in {report['seconds']:.1f} s")
    return "\n".join(rows)


def write_report(result: DesignResult, task: Task, catalog: Catalog, out: Path) -> dict:
    """design_1.yaml… (each `plugwork discover --bus virtual:FILE` builds), report.json and
    report.txt, written all or nothing into `out`; returns the report."""
    files = {f"design_{i + 1}.yaml": assembly_yaml(e.candidate.assembly(catalog, f"design_{i + 1}"))
             for i, e in enumerate(result.best)}
    report = report_json(result, task, list(files))
    files["report.json"] = json.dumps(report, indent=2) + "\n"
    files["report.txt"] = table(report) + "\n"
    write_all(Path(out), files)
    for stale in Path(out).glob("design_*.yaml"):  # proposals of an earlier run in this folder
        if stale.name not in files:
            stale.unlink()
    return report
