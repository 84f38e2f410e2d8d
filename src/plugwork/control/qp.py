"""Strict priorities by a sequence of QPs in δτ, solved with DAQP.

Level k minimises its tasks' least squares ‖A δτ − b‖² subject to the limits and to every
higher level's task values staying within a small band around their optimum (an exact
equality plus active bounds can be reported infeasible).
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

from .kernels import add_priority, least_squares_terms

REGULARISATION = 1e-9


@dataclass
class Solution:
    """The last level's solution, or why a level failed."""

    x: np.ndarray | None
    ok: bool
    reason: str = ""


_SENSE: dict[int, np.ndarray] = {}


def _sense(m: int) -> np.ndarray:
    """All-inequality constraint types for DAQP (read only, so shared per size)."""
    s = _SENSE.get(m)
    if s is None:
        s = _SENSE[m] = np.zeros(m, dtype=np.int32)
    return s


def level_failure(level: int, flag: int) -> str:
    """Why a level failed, in the words the controller's status uses."""
    return f"level {level}: QP {'infeasible' if flag == -1 else 'failed'} (DAQP exit flag {flag})"


def solve_levels(levels, G: np.ndarray, lower: np.ndarray, upper: np.ndarray, tolerance: float) -> Solution:
    """levels: (A, b) per priority; lower ≤ [x; G x] ≤ upper (DAQP: simple bounds first).

    A non-finite solution is not checked here: it fails the next level or the caller's
    torque check, which both fall back."""
    x = None
    last = len(levels)
    for k, (A, b) in enumerate(levels, start=1):
        H, f = least_squares_terms(A, b, REGULARISATION)
        x, _, flag, _ = daqp.solve(H, f, G, upper, lower, _sense(upper.shape[0]))
        if flag < 1:
            return Solution(None, False, level_failure(k, flag))
        if k < last:
            G, lower, upper = add_priority(G, lower, upper, A, x, tolerance)
    return Solution(x, True)
