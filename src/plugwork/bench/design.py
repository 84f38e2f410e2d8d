"""`plugwork bench design`: the design assistant's speed, pruning, and how soon it finds
the optimum that brute force over the whole space finds.

- `evaluations_per_s_per_core`: full evaluations (model, IK at 20 points, torques,
  collisions where they get that far) of seeded random chains of 5 to 8 modules on the
  paper's sheet 1, in one process.
- On SMALL_TASK (2457 candidates): brute force evaluates every one; the assistant (auto:
  exhaustive, cheapest first) and the beam are timed to the first candidate with the
  optimal objective. `pruned_fraction` is the assistant's.
- `speedup_2_workers`: the same beam search on sheet 1 (1200 evaluations) in one process
  and on two local workers (their start-up not counted), two interleaved pairs.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from ..catalog import load_catalog
from ..design import Candidate, Evaluator, load_task, parse_task, search
from ..design.search import parent
from ..design.workers import InProcess, LocalPool
from ..examples import task_path

#: a space small enough for brute force: 3 connectors × (9 + 9² + 9³) chains of a medium
#: elbow, a medium straight joint (four mount angles each) and a straight link; its points
#: are where a straight joint, a link and an elbow reach them (the optimum: five modules)
SMALL_TASK = {
    "tool": "pen_tool", "base_module": "base_single", "payload_kg": 0.5,
    "modules": ["joint_elbow_m", "joint_straight_m", "link_straight"],
    "points": [{"xyz": [-0.0532, 0.1721, 0.728]}, {"xyz": [0.1028, 0.1881, 0.6683]},
               {"xyz": [-0.0928, 0.0596, 0.7868]}, {"xyz": [-0.0, 0.2294, 0.6013]}],
    "limits": {"max_modules": 5},
}


def brute_force(task, catalog) -> list:
    """Every candidate of the space evaluated, shortest first (each IK started from its
    parent's solutions, as in the search; a parent a bound rules out gives none)."""
    ev = Evaluator(task, catalog)
    s = ev.space
    out, solutions = [], {}
    for n in range(1, s.max_parts + 1):
        for (b, conn), t, parts in itertools.product(s.bases, s.tools, itertools.product(s.parts, repeat=n)):
            c = Candidate(b, conn, parts, t)
            ruled_out = bool(ev.bounds(c)[0])
            e = ev.evaluate(c, None if ruled_out else solutions.get(parent(c).key))
            if not ruled_out:
                solutions[c.key] = e.solutions
            out.append((e, ruled_out))
    return out


def _random_chains(ev: Evaluator, n: int, seed: int = 0) -> list[Candidate]:
    rng = np.random.default_rng(seed)
    s = ev.space
    out = []
    while len(out) < n:
        parts = tuple(s.parts[k] for k in rng.integers(0, len(s.parts), rng.integers(3, 7)))
        base, conn = s.bases[rng.integers(len(s.bases))]
        out.append(Candidate(base, conn, parts, s.tools[0]))
    return out


def _to_optimum(result, optimum: float) -> tuple[int, float]:
    for evaluated, value, seconds in result.history:
        if value <= optimum:
            return evaluated, seconds
    return -1, float("nan")


def bench_design(args) -> dict[str, tuple[float, str]]:
    """The figures of the module docstring."""
    catalog = load_catalog()
    sheet = load_task(task_path("sheet1"))
    ev = Evaluator(sheet, catalog)
    chains = _random_chains(ev, 200 if not args.repeat else args.repeat)
    ev.evaluate(chains[0])  # numba's cache loaded
    t = time.perf_counter()
    feasible = sum(ev.evaluate(c).feasible for c in chains)
    per_s = len(chains) / (time.perf_counter() - t)

    small = parse_task(SMALL_TASK)
    t = time.perf_counter()
    brute = brute_force(small, catalog)
    brute_s = time.perf_counter() - t
    optimum = min(e.objective for e, _ in brute if e.feasible)
    found = search(small, catalog, top=5)
    beam = search(small, catalog, top=5, method="beam")
    to_opt, to_opt_s = _to_optimum(found, optimum)
    beam_to_opt, beam_to_opt_s = _to_optimum(beam, optimum)

    budget, pairs = 1200, []
    pool = LocalPool(sheet, catalog, 2)  # returns with both processes up and their kernels loaded
    try:
        for _ in range(2):  # interleaved: this machine's speed drifts between runs
            one = search(sheet, catalog, top=3, budget=budget, method="beam", pool=InProcess(sheet, catalog))
            two = search(sheet, catalog, top=3, budget=budget, method="beam", pool=pool)
            pairs.append((one.seconds, two.seconds))
    finally:
        pool.close()
    same = [e.candidate.key for e in one.best] == [e.candidate.key for e in two.best]
    t1, t2 = (float(np.median(x)) for x in zip(*pairs))
    speedup = float(np.median([a / b for a, b in pairs]))
    return {
        "evaluations_per_s_per_core": (per_s, "1/s (20-point task, 5-8 modules)"),
        "feasible_of_random": (feasible, f"of {len(chains)}"),
        "space_size": (len(brute), "candidates (SMALL_TASK)"),
        "brute_force_s": (brute_s, "s"),
        "optimum": (optimum, "modules"),
        "pruned_fraction": (found.pruned_fraction, ""),
        "evaluations_to_optimum": (to_opt, "evaluations"),
        "evaluations_to_optimum_fraction": (to_opt / len(brute), "of brute force"),
        "time_to_optimum_s": (to_opt_s, "s"),
        "search_s": (found.seconds, f"s ({found.method}, top 5 certain)"),
        "beam_evaluations_to_optimum": (beam_to_opt, "evaluations"),
        "beam_evaluations_to_optimum_fraction": (beam_to_opt / len(brute), "of brute force"),
        "beam_time_to_optimum_s": (beam_to_opt_s, "s"),
        "sheet1_beam_s_1_worker": (t1, f"s ({one.evaluated} evaluations, median of 2)"),
        "sheet1_beam_s_2_workers": (t2, "s"),
        "speedup_2_workers": (speedup, "x (median of 2 interleaved pairs)"),
        "same_result_1_and_2_workers": (float(same), "1 = yes"),
    }
