"""A way from a proposal's home pose to the task's first point, as a person running the
built robot needs one: the straight line in joint space, else through one waypoint, free
of self-collision and obstacles. Both ends lie inside the joint limits (the IK keeps its
solutions there), so every line between them does too; samples are close enough (STEP on
the joint that moves most) that no touch of these shapes hides between two of them."""

from __future__ import annotations

import numpy as np

from .collide import Collider

STEP = 0.05  # rad (m) between two samples, on the joint that moves most
WAYPOINTS = 16  # seeded waypoints tried when the straight line touches


def line(a: np.ndarray, b: np.ndarray, step: float = STEP) -> np.ndarray:
    """Samples from a to b, both included."""
    n = max(1, int(np.ceil(np.abs(b - a).max(initial=0.0) / step)))
    return a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)


def home_path(collider: Collider, home: np.ndarray, goal: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              seed: int = 0) -> tuple[list[np.ndarray] | None, str]:
    """(the corners of a collision-free way from `home` to `goal`, straight lines between
    them: [home, goal] or [home, waypoint, goal]; '') or (None, why not)."""
    at_home = collider.touching(home)
    if at_home:
        return None, f"{at_home} at the home pose"
    straight = line(home, goal)
    n, hit = collider.first(straight)
    if n < 0:
        return [home, goal], ""
    rng = np.random.default_rng(seed)
    for _ in range(WAYPOINTS):
        w = rng.uniform(lower, upper)
        if collider.first(line(home, w))[0] < 0 and collider.first(line(w, goal))[0] < 0:
            return [home, w, goal], ""
    return None, f"{hit} {n / (len(straight) - 1):.0%} of the straight way, and no way through {WAYPOINTS} waypoints"
