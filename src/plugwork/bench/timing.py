"""Small timing helpers: medians of repeated runs, never a single sample."""

from __future__ import annotations

import statistics
import time
from typing import Callable


def median_seconds(fn: Callable[[], object], repeat: int, warmup: int = 3) -> float:
    """The median of `repeat` timed calls, after `warmup` untimed ones."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def per_call_seconds(fn: Callable[[], object], calls: int, rounds: int = 7) -> float:
    """Median over rounds of the mean time of `calls` back-to-back calls (for µs-scale work)."""
    fn()
    samples = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - t0) / calls)
    return statistics.median(samples)


def interleaved_ratio(fn: Callable[[], object], base: Callable[[], object], calls: int,
                      rounds: int = 15) -> tuple[float, float]:
    """Per-call seconds of `fn` and of `base`, their rounds alternating so that a machine that
    speeds up or slows down during the run affects both alike (one after the other, the
    slower could measure faster)."""
    fn(), base()
    a, b = [], []
    for _ in range(rounds):
        for f, out in ((fn, a), (base, b)):
            t0 = time.perf_counter()
            for _ in range(calls):
                f()
            out.append((time.perf_counter() - t0) / calls)
    return statistics.median(a), statistics.median(b)
