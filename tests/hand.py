"""A person's hand in the tests, through the API only: the simulated hand guides the tip to
a point (`POST /rig/hand` with a target), and lets go once the tip rests there."""

from __future__ import annotations

import time
from typing import Callable

import numpy as np


def guide(state: Callable[[], dict], go: Callable[[list], object], release: Callable[[], object], target, *,
          tolerance: float = 0.003, timeout: float = 20.0, frame: str = "ee_A") -> None:
    target = np.asarray(target, float)
    end = time.monotonic() + timeout
    go(target.tolist())
    try:
        while True:
            s = state()
            p = np.array(s["tips"][frame]["position"])
            if np.linalg.norm(p - target) < tolerance and max(abs(x) for x in s["v"]) < 0.02:
                return
            assert time.monotonic() < end, f"the hand could not bring the tip to {target}: at {p}"
            time.sleep(0.02)
    finally:
        release()
