"""Benchmarks behind `plugwork bench NAME`: each returns {key: (value, unit)}."""

from .model import bench_model

BENCHMARKS = {"model": bench_model}
