"""Benchmarks behind `plugwork bench NAME`: each returns {key: (value, unit)}."""

from .control import bench_control
from .model import bench_model

BENCHMARKS = {"model": bench_model, "control": bench_control}
