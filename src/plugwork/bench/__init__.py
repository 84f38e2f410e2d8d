"""Benchmarks behind `plugwork bench NAME`: each returns {key: (value, unit)}.

Imported only when one runs: the command line lists their names without importing what
they measure (the controller, numba, MuJoCo), which would cost every command ~0.2 s.
"""

from __future__ import annotations

from importlib import import_module

NAMES = ("app", "control", "design", "ethercat", "faults", "identify", "model", "moves", "reconfigure", "record")


def run(name: str, args) -> dict[str, tuple[float, str]]:
    """Run the benchmark `name` (imported only now) and return its figures."""
    return getattr(import_module(f".{name}", __name__), f"bench_{name}")(args)
